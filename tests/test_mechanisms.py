"""The mechanism seam (issue 19): the derived NOC model, the 3-PRS against an independent
implementation and its check values, its robot files, and a plan on it."""

from __future__ import annotations

import dataclasses
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from cli_run import run
from prs_reference import Prs
from states import random_states

from pmplan import ConfigError, Robot, load_problem, solve
from pmplan.mechanisms import MECHANISMS, get_mechanism
from pmplan.mechanisms.pur_psr.params import PhysicalConsistencyWarning
from pmplan.model.presets import preset_path

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"

#: The derived model against the 2PUR-PSR's hand-derived one (relative to the largest
#: value): measured 1.9e-16 over every quantity (docs/mechanisms.md); the 3-PRS's derived
#: NOC blocks by eq. (41) against its inverse dynamics: measured 4.5e-16 (f), 2.1e-17.
DERIVED_RTOL = 1e-14
#: docs/mechanisms.md's table of the shipped 3-PRS problems, each figure within one unit
#: of its last digit: prs_min_force's integral of f^T f [N^2 s] and peak |f| [N]; the
#: durations of prs_min_time and prs_path_time_optimal [s]; TOPP-RA's on the path [ms] and
#: how far below the collocation plan it lies [%].
PRS_MIN_FORCE = ("781.25", "30.7")
PRS_DURATION = {"prs_min_time": "0.1539", "prs_path_time_optimal": "0.1502"}
PRS_RETIME_MS = "147.16"
PRS_RETIME_BELOW_PCT = "2"
#: The independent 3-PRS: parasitic motion by Newton's method and q [m]; forces by
#: finite-difference virtual power (its stencils' error is about 1e-9 N here).
Q_ATOL = 1e-9
FORCE_RTOL = 1e-5
#: docs/mechanisms.md's check values are printed to 6-7 significant digits.
CHECK_RTOL = 1e-5
#: The power balance f . q_d = dE/dt by a central difference of E (step DT [s]).
POWER_RTOL = 1e-6
DT = 1e-5


def quiet(name: str) -> Robot:
    """A preset, the paper's inertia warning silenced."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        return Robot.preset(name)


def rel(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / max |b|."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


# ----------------------------------------------------------------- the derived model
@pytest.mark.parametrize("preset", ["paper", "physical"])
def test_derived_model_equals_the_hand_derived_closed_form(preset):
    robot = quiet(preset)
    hand, derived = robot.fn, robot.derived_fn
    eta, eta_d, eta_dd = (v.T for v in random_states(robot, 30, seed=19))
    pairs = {
        "f": (
            hand.inverse_dynamics(eta, eta_d, eta_dd),
            derived.inverse_dynamics(eta, eta_d, eta_dd),
        ),
        "M_eta": (hand.mass_matrix.map(30)(eta), derived.mass_matrix.map(30)(eta)),
        "h": (hand.bias(eta, eta_d), derived.bias(eta, eta_d)),
        "q": (hand.ik(eta=eta)["q"], derived.ik(eta=eta)["q"]),
        "J_q": (hand.maps(eta=eta, eta_d=eta_d)["J_q"], derived.maps(eta=eta, eta_d=eta_d)["J_q"]),
        "K_p": (hand.maps(eta=eta, eta_d=eta_d)["K_p"], derived.maps(eta=eta, eta_d=eta_d)["K_p"]),
        "t_d": (
            hand.twists(eta=eta, eta_d=eta_d, eta_dd=eta_dd)["t_d"],
            derived.twists(eta=eta, eta_d=eta_d, eta_dd=eta_dd)["t_d"],
        ),
        "kinetic": (hand.energy(eta, eta_d)[0], derived.energy(eta, eta_d)[0]),
        "potential": (hand.energy(eta, eta_d)[1], derived.energy(eta, eta_d)[1]),
        "det_Jq": (hand.ik(eta=eta)["det_Jq"], derived.ik(eta=eta)["det_Jq"]),
    }
    for name, (a, b) in pairs.items():
        assert rel(b, a) <= DERIVED_RTOL, f"{preset}: derived {name} differs by {rel(b, a):.2e}"


def test_derived_noc_matrices_give_the_inverse_dynamics():
    """f from the paper's block matrices (41) of the derived model: J_q^T f =
    T^T (M (T eta_dd + T_d eta_d) + W T eta_d - G g), and T^T w_CS = J_q^T."""
    robot = quiet("prs")
    eta, eta_d, eta_dd = (v[0] for v in random_states(robot, 1, seed=5))
    noc = {k: np.asarray(v) for k, v in robot.derived_fn.noc(eta=eta, eta_d=eta_d).items()}
    T, T_d, M, W, G, g, w = (noc[k] for k in ("T", "T_d", "M", "W", "G", "g", "w_CS"))
    J_q = np.asarray(robot.fn.maps(eta=eta, eta_d=eta_d)["J_q"])
    lhs = T.T @ (M @ (T @ eta_dd + T_d @ eta_d) + W @ T @ eta_d - G @ g.ravel())
    f = np.linalg.solve(J_q.T, lhs)
    assert rel(f, robot.actuation_forces(eta, eta_d, eta_dd)) <= DERIVED_RTOL
    assert rel(T.T @ w, J_q.T) <= DERIVED_RTOL, "T^T w_CS != J_q^T"


def _stated(value: float, stated: str, what: str) -> None:
    """value within one unit of the last digit of the figure as docs/mechanisms.md writes it."""
    unit = 10.0 ** -(len(stated.split(".")[1]) if "." in stated else 0)
    assert abs(value - float(stated)) <= unit, f"{what}: recomputed {value:.6g}, stated {stated}"


# ------------------------------------------------------------------------ the 3-PRS
def test_3prs_check_values_of_its_page():
    robot = quiet("prs")
    eta = np.array([0.40, 0.20, -0.10])
    pose = robot.inverse_kinematics(eta)
    got = [pose.parasitic["psi"], pose.parasitic["x"], pose.parasitic["y"], *pose.q]
    want = [-1.004175e-2, 9.991418e-4, 7.368836e-4, 0.107092, 0.140607, 0.105117]
    np.testing.assert_allclose(got, want, rtol=CHECK_RTOL, err_msg="psi, x, y, q")
    np.testing.assert_allclose(
        robot.static_forces(eta), [22.9779, 21.6172, 23.0939], rtol=CHECK_RTOL, err_msg="static"
    )
    f = robot.actuation_forces(eta, [0.1, 0.5, -0.4], [2.0, -5.0, 8.0])
    np.testing.assert_allclose(f, [29.1085, 24.4806, 27.8216], rtol=CHECK_RTOL, err_msg="f")


def _unseen_prs_file(tmp_path: Path, seed: int) -> Path:
    """A 3-PRS robot file of random geometry and mass properties (seeded)."""
    rng = np.random.default_rng(seed)
    r_base = rng.uniform(0.15, 0.30)
    r_platform = rng.uniform(0.06, 0.14)
    leg = rng.uniform(0.25, 0.40)
    i_s, i_l, i_p = rng.uniform(1e-5, 1e-3), rng.uniform(1e-3, 5e-3), rng.uniform(5e-3, 1e-2)
    text = f"""mechanism = "3prs"
[meta]
name = "unseen{seed}"
[geometry]
r_base = {r_base!r}
r_platform = {r_platform!r}
leg = {leg!r}
[slider]
mass = {rng.uniform(0.3, 2.0)!r}
inertia = [{i_s!r}, {i_s * rng.uniform(0.9, 1.1)!r}, {i_s * rng.uniform(0.9, 1.1)!r}]
[leg]
mass = {rng.uniform(0.2, 1.0)!r}
com_from_a = {leg * rng.uniform(0.2, 0.8)!r}
inertia = [{i_l!r}, {i_l * rng.uniform(0.99, 1.0)!r}, {i_l * rng.uniform(0.02, 0.05)!r}]
[platform]
mass = {rng.uniform(1.0, 6.0)!r}
inertia = [{i_p!r}, {i_p * rng.uniform(0.9, 1.1)!r}, {i_p * rng.uniform(1.5, 1.8)!r}]
[workspace]
z = [{0.8 * leg!r}, {1.1 * leg!r}]
theta = [-0.2, 0.2]
phi = [-0.2, 0.2]
"""
    path = tmp_path / f"unseen{seed}.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("seed", [1, 2])
def test_3prs_equals_an_independent_implementation_on_an_unseen_robot_file(tmp_path, seed):
    path = _unseen_prs_file(tmp_path, seed)
    robot = Robot.from_file(path)
    ref = Prs.from_file(path)
    rng = np.random.default_rng(100 + seed)
    ws = robot.params.workspace
    for _ in range(4):
        eta = rng.uniform(
            ws.lower + 0.2 * (ws.upper - ws.lower), ws.upper - 0.2 * (ws.upper - ws.lower)
        )
        eta_d = rng.normal(size=3) * [0.1, 0.5, 0.5]
        eta_dd = rng.normal(size=3) * [1.0, 5.0, 5.0]
        pose = robot.inverse_kinematics(eta)
        par = ref.parasitic(eta)
        np.testing.assert_allclose(
            [pose.parasitic[k] for k in ("x", "y", "psi")], par, atol=Q_ATOL, err_msg="x, y, psi"
        )
        np.testing.assert_allclose(pose.q, ref.q(eta), atol=Q_ATOL, err_msg="q")
        f = robot.actuation_forces(eta, eta_d, eta_dd)
        f_ref = ref.forces(eta, eta_d, eta_dd)
        assert rel(f, f_ref) <= FORCE_RTOL, f"f {f} vs independent {f_ref} at eta = {eta}"


def test_3prs_power_balance_along_a_quintic():
    """f . q_d = dE/dt (E = kinetic + potential), an identity the NOC forces must satisfy."""
    from pmplan.motion.trajectory import quintic

    robot = quiet("prs")
    T = 0.5
    t = np.linspace(0.05, 0.45, 9)

    def traj(times: np.ndarray):
        return quintic(times, [0.36, -0.15, 0.1], [0.45, 0.15, -0.1], T)

    tr = traj(t)
    f = robot.actuation_forces(tr.eta, tr.eta_d, tr.eta_dd)
    q_d = robot.actuator_velocities(tr.eta, tr.eta_d)
    power = np.sum(f * q_d, axis=1)
    E = []
    for s in (-1.0, 1.0):
        tr_s = traj(t + s * DT)
        E.append([sum(robot.energy(e, ed)) for e, ed in zip(tr_s.eta, tr_s.eta_d, strict=True)])
    dEdt = (np.asarray(E[1]) - np.asarray(E[0])) / (2 * DT)
    assert rel(power, dEdt) <= POWER_RTOL, f"f . q_d {power} vs dE/dt {dEdt}"


def test_3prs_not_over_constrained_has_no_deformation_objective(tmp_path):
    text = (
        (PROBLEMS / "prs_min_force.toml")
        .read_text()
        .replace("force_l2 = 1.0", "force_l2 = 1.0\ndeformation_l2 = 1.0")
    )
    bad = tmp_path / "prs_deformation.toml"
    bad.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_problem(bad)
    msg = str(info.value)
    assert "objective.deformation_l2" in msg and "3-PRS" in msg and "\n" not in msg, msg


@pytest.mark.slow  # a full solve (kept under 10 min for the fast suite; CI runs slow)
def test_3prs_minimum_time_plan_is_verified_and_rides_its_force_bound():
    problem = load_problem(PROBLEMS / "prs_min_time.toml")
    result = solve(problem)
    assert result.success and result.verification.passed, result.verification
    f_max = float(problem.limits.f_max[0])
    peak = float(result.peak_forces.max())
    assert abs(peak - f_max) <= 5e-3 * f_max, f"peak |f| {peak} N does not ride f_max {f_max} N"
    _stated(result.duration, PRS_DURATION["prs_min_time"], "prs_min_time: duration [s]")
    assert list(result.trajectory.extra)[:3] == ["x", "y", "psi"], list(result.trajectory.extra)


# ----------------------------------------------------------------------- robot files
def _prs_text() -> str:
    return preset_path("prs").read_text()


@pytest.mark.parametrize(
    "edit, key",
    [
        (lambda s: s.replace('mechanism = "3prs"', 'mechanism = "4rrr"'), "mechanism"),
        (lambda s: s.replace("leg = 0.30", "l3 = 0.30"), "geometry.l3"),
        (lambda s: s.replace("[leg]", "[link12]"), "link12"),
        (lambda s: s.replace("leg = 0.30", "leg = 0.05"), "geometry.leg"),
        (
            lambda s: (
                s.replace("leg = 0.30", "leg = 0.105")
                .replace("com_from_a = 0.15", "com_from_a = 0.05")
                .replace("theta = [-0.30, 0.30]", "theta = [0.6, 0.8]")
            ),
            "geometry",
        ),
        (lambda s: s.replace('mechanism = "3prs"', "mechanism = 3"), "mechanism"),
    ],
    ids=[
        "unknown mechanism",
        "2PUR-PSR key",
        "2PUR-PSR section",
        "leg too short",
        "unreachable",
        "not a string",
    ],
)
def test_bad_3prs_robot_files_name_file_key_and_value(tmp_path, capsys, edit, key):
    path = tmp_path / "bad.toml"
    path.write_text(edit(_prs_text()))
    with pytest.raises(ConfigError) as info:
        Robot.from_file(path)
    msg = str(info.value)
    assert str(path) in msg and f"'{key}'" in msg and "\n" not in msg, msg
    out = tmp_path / "out"
    r = run(["forces", "--robot", path, "--out", out], capsys).check(bad_input=True)
    assert r.status == 2 and not out.exists(), r.err


def test_a_2pur_psr_file_with_3prs_keys_is_refused(tmp_path):
    path = tmp_path / "mixed.toml"
    path.write_text(preset_path("paper").read_text() + "\n[strokes]\nq = [0.0, 0.3]\n")
    with pytest.raises(ConfigError, match="'strokes'"):
        Robot.from_file(path)


def test_a_pose_out_of_the_3prs_reach_is_a_pose_error():
    """A leg barely longer than the rails' offset: a tilt of 0.7 rad pulls two joints too
    far in (the vertical rails never limit the heave itself)."""
    from pmplan import UnreachablePoseError

    base = quiet("prs").params
    robot = Robot(
        base.with_changes(leg=0.105, leg_body=dataclasses.replace(base.leg_body, com_from_a=0.05))
    )
    robot.check_poses([0.4, 0.0, 0.0])
    with pytest.raises(UnreachablePoseError, match=r"leg 2 \(q2\), leg 3 \(q3\)") as info:
        robot.inverse_kinematics([0.4, 0.7, 0.0])
    assert "z, theta, phi" in str(info.value), str(info.value)


def test_registry_names_the_shipped_mechanisms():
    assert {"2pur-psr", "3prs"} <= set(MECHANISMS)
    for name, mech in MECHANISMS.items():
        assert get_mechanism(name) is mech
        assert mech.n == len(mech.eta) and mech.m == len(mech.actuators)
    with pytest.raises(ConfigError, match="unknown mechanism"):
        get_mechanism("3rps")


def test_forces_command_on_the_3prs(tmp_path, capsys):
    out = tmp_path / "f"
    r = run(["forces", "--robot", "prs", "--out", out], capsys).check()
    assert r.status == 0, r.err
    header = (out / "forces.csv").read_text().splitlines()[0].split(",")
    assert header[10:13] == ["x", "y", "psi"] and header[-3:] == ["f1", "f2", "f3"], header
    assert math.isfinite(float((out / "forces.csv").read_text().splitlines()[-1].split(",")[-1]))


@pytest.mark.parametrize("name", ["prs_min_force", "prs_path_time_optimal"])
def test_shipped_3prs_problems_are_verified_on_the_dense_grid(name):
    problem = load_problem(PROBLEMS / f"{name}.toml")
    result = solve(problem)
    ver = result.verification
    assert result.success and ver.passed, f"{name}: {ver}"
    assert ver.max_limit_violation <= problem.verify.limit_tol, ver
    # The NLP's force polynomial against the model on the dense grid, asserted directly.
    assert ver.force_difference_rel <= problem.verify.force_tol, ver
    if name == "prs_min_force":
        _stated(result.force_l2, PRS_MIN_FORCE[0], f"{name}: integral of f^T f [N^2 s]")
        _stated(float(result.peak_forces.max()), PRS_MIN_FORCE[1], f"{name}: peak |f| [N]")
    else:
        _stated(result.duration, PRS_DURATION[name], f"{name}: duration [s]")


def test_retiming_the_3prs_path_rides_f_max_and_matches_the_planner():
    """TOPP-RA along the same path as the min-time OCP: its duration is no longer than the
    OCP's (it is time-optimal on the path) and not much shorter (same limits)."""
    from pmplan import retime

    problem = load_problem(PROBLEMS / "prs_path_time_optimal.toml")
    timed = retime(problem.robot, problem.path, problem.limits, gridpoints=problem.gridpoints)
    assert timed.max_usage <= 1.0 + 1e-3 and timed.max_usage >= 0.99, timed.max_usage
    planned = solve(problem)
    assert timed.duration <= planned.duration * (1 + 2e-3), (timed.duration, planned.duration)
    assert timed.duration >= planned.duration * 0.97, (timed.duration, planned.duration)
    _stated(1e3 * timed.duration, PRS_RETIME_MS, "TOPP-RA's duration on the 3-PRS path [ms]")
    below = 100 * (1 - timed.duration / planned.duration)
    _stated(below, PRS_RETIME_BELOW_PCT, "TOPP-RA below the collocation plan [%]")
    assert timed.active_fraction()["f2"] > 0.99, "actuator 2 is not at f_max throughout"
