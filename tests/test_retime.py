"""Time-optimal retiming (pmplan.retiming, TOPP-RA) against independent references.

- the path coefficients a, b, c against the independent Lagrange formulation
  (pmplan.mechanisms.pur_psr.lagrange) of the inverse dynamics;
- forces (by the closed-form model and by Lagrange) and speeds on the dense
  time grid within 1.001 x their limits;
- the bang-bang property: away from the ends some limit is (nearly) active;
- convergence in the gridpoints, towards the time-optimal duration found by a
  different algorithm: numerical integration of the phase plane (forward at
  maximum acceleration from s = 0, backward at maximum deceleration from s = 1,
  meeting at the switch; valid here since one switch is optimal);
- failures: an unreachable pose on the path, a force limit below the static load;
- the ``pmplan retime`` command on the shipped problem file;
- the planner: its min-time OCP constrained to the same path (s a state) agrees
  within 1 %, and its min-time OCP with the path left free is no slower.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pmplan import PoseError, Robot, SolveError
from pmplan.mechanisms.pur_psr.lagrange import lagrange_inverse_dynamics
from pmplan.mechanisms.pur_psr.params import PhysicalConsistencyWarning
from pmplan.model.presets import preset_path
from pmplan.motion.path import GeometricPath
from pmplan.motion.trajectory import PAPER_END, PAPER_START, paper_trajectory
from pmplan.retiming import RetimeLimits, path_coefficients, retime

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "problems" / "paper_path_time_optimal.toml"

#: The issue's tolerance on limits over the dense time grid.
LIMIT_RTOL = 1e-3
#: Two exact formulations of the same forces (NOC closed form vs Lagrange), relative to f_max.
TOL_EXACT = 1e-9
#: "Nearly active": every dense sample away from the ends uses at least this much of a limit...
NEARLY_ACTIVE = 0.9
#: ...and all but SWITCH_SHARE of them at least 1 - BANG_RTOL (dips sit at switches).
BANG_RTOL = 0.02
SWITCH_SHARE = 0.01
#: Share of the duration at each end excluded from the bang-bang check.
END_SHARE = 0.02
#: Duration with 800 gridpoints vs the phase-plane integration (measured: 0.25 %).
TOL_CONVERGED = 5e-3
F_MAX = 300.0


@pytest.fixture(scope="module")
def robot() -> Robot:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        return Robot.preset("paper")


@pytest.fixture(scope="module")
def line() -> GeometricPath:
    return GeometricPath.line(PAPER_START, PAPER_END)


@pytest.fixture(scope="module")
def curve() -> GeometricPath:
    return GeometricPath.from_waypoints(
        [
            [0.025, -0.15, -0.10],
            [0.045, 0.05, -0.12],
            [0.060, 0.10, 0.05],
            [0.075, -0.05, 0.15],
        ]
    )


@pytest.fixture(scope="module")
def paper_result(robot, line):
    return retime(robot, line, RetimeLimits(f_max=F_MAX), gridpoints=200)


def test_only_the_bridge_imports_toppra():
    """pmplan, its CLI and every retiming module but the bridge import without toppra
    (RetimeLimits too); the bridge does import it, so the check can fail."""
    code = (
        "import sys\n"
        "import pmplan, pmplan.cli, pmplan.retiming\n"
        "import pmplan.retiming.limits, pmplan.retiming.coefficients\n"
        "import pmplan.retiming.verify, pmplan.retiming.retime\n"
        "pmplan.cli.build_parser()\n"
        "pmplan.retiming.RetimeLimits(f_max=300.0, q_d_max=1.0)\n"
        "before = 'toppra' in sys.modules\n"
        "import pmplan.retiming.bridge\n"
        "print(before, 'toppra' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "True"], f"toppra loaded (before, after): {out.stdout}"


def test_path_coefficients_match_the_lagrange_inverse_dynamics(robot, curve):
    """a s_dd + b s_d^2 + c = f(eta, eta_s s_d, eta_s s_dd + eta_ss s_d^2) by Lagrange."""
    rng = np.random.default_rng(11)
    s = rng.uniform(0, 1, 20)
    s_d = rng.uniform(0.5, 20.0, 20)
    s_dd = rng.uniform(-500.0, 500.0, 20)
    eta, e_s, e_ss = curve.eta(s), curve.eta_s(s), curve.eta_ss(s)
    a, b, c, q_s = (np.asarray(v).T for v in path_coefficients(robot)(eta.T, e_s.T, e_ss.T))
    f = a * s_dd[:, None] + b * (s_d**2)[:, None] + c
    lag = lagrange_inverse_dynamics(robot.params)
    eta_d = e_s * s_d[:, None]
    eta_dd = e_s * s_dd[:, None] + e_ss * (s_d**2)[:, None]
    f_ref = np.asarray(lag(eta.T, eta_d.T, eta_dd.T)).T
    scale = np.abs(f_ref).max()
    np.testing.assert_allclose(
        f, f_ref, atol=TOL_EXACT * scale, err_msg="a s_dd + b s_d^2 + c vs Lagrange forces"
    )
    np.testing.assert_allclose(
        q_s * s_d[:, None],
        robot.actuator_velocities(eta, eta_d),
        atol=1e-12,
        err_msg="q_s s_d vs J_q eta_d",
    )


def test_paper_path_forces_within_limits_on_the_dense_grid(robot, paper_result):
    r = paper_result
    tr = r.trajectory
    assert r.status == "Ok"
    assert 0.1 < r.duration < 0.5, f"duration {r.duration} s is implausible"
    # The motion follows the path: eta(t) = path(s(t)).
    np.testing.assert_allclose(
        tr.eta, GeometricPath.line(PAPER_START, PAPER_END).eta(tr.extra["s"]), atol=1e-12
    )
    for name, fn in (
        ("NOC closed form", robot.fn.inverse_dynamics),
        ("Lagrange", lagrange_inverse_dynamics(robot.params)),
    ):
        f = np.asarray(fn(tr.eta.T, tr.eta_d.T, tr.eta_dd.T)).T
        peak = np.abs(f).max()
        assert peak <= F_MAX * (1 + LIMIT_RTOL) + TOL_EXACT * F_MAX, (
            f"{name}: peak |f| = {peak:.6f} N exceeds 1.001 x {F_MAX} N"
        )
    assert r.max_usage <= 1 + LIMIT_RTOL


@pytest.mark.parametrize(
    "limits",
    [
        {"f_max": F_MAX, "q_d_max": 1.0},
        {"f_max": [400.0, 350.0, 300.0], "q_d_max": [1.5, 0.6, 0.5], "eta_d_max": [0.5, 3.0, 3.0]},
    ],
    ids=["force+speed", "all-three"],
)
def test_speeds_and_forces_within_limits_on_a_curved_path(robot, curve, limits):
    r = retime(robot, curve, limits, gridpoints=300)
    tr = r.trajectory
    lim = RetimeLimits.coerce(limits)
    f = robot.actuation_forces(tr.eta, tr.eta_d, tr.eta_dd)
    q_d = robot.actuator_velocities(tr.eta, tr.eta_d)
    checks = [("force", np.abs(f) / lim.f_max), ("actuator speed", np.abs(q_d) / lim.q_d_max)]
    if lim.eta_d_max is not None:
        checks.append(("eta_d", np.abs(tr.eta_d) / lim.eta_d_max))
    for what, usage in checks:
        assert usage.max() <= 1 + LIMIT_RTOL, f"{what}: {usage.max():.6f} x its limit"
    speed_used = np.abs(q_d).max(axis=0) / lim.q_d_max
    assert speed_used.max() > 1 - BANG_RTOL, "the speed limit never binds: a weak test case"


def _bang_bang(r) -> tuple[float, float]:
    t = r.trajectory.t
    inner = (t > END_SHARE * r.duration) & (t < (1 - END_SHARE) * r.duration)
    best = r.usage[inner].max(axis=1)
    return float(best.min()), float(np.mean(best < 1 - BANG_RTOL))


@pytest.mark.parametrize("case", ["paper-line", "curve-with-speed-limit"])
def test_some_limit_is_active_at_every_instant(robot, line, curve, paper_result, case):
    if case == "paper-line":
        r = paper_result
    else:
        r = retime(robot, curve, {"f_max": F_MAX, "q_d_max": 1.0}, gridpoints=300)
    lowest, share_off = _bang_bang(r)
    assert lowest >= NEARLY_ACTIVE, f"{case}: at some instant the most used limit is at {lowest}"
    assert share_off <= SWITCH_SHARE, (
        f"{case}: {100 * share_off:.2f} % of instants have no limit within {BANG_RTOL} of active"
    )


def phase_plane_duration(robot: Robot, path: GeometricPath, f_max: float) -> float:
    """Minimum time along path under |f_i| <= f_max, by phase-plane integration (one switch).

    Backward from (s, s_d) = (1, 0) at the largest deceleration until the
    velocity limit curve or s = 0; forward from (0, 0) at the largest
    acceleration until it meets the backward curve. Not toppra, not a grid.
    """
    fn = path_coefficients(robot)

    def u_range(s: float, x: float) -> tuple[float, float]:
        a, b, c = (
            np.asarray(v).ravel() for v in fn(path.eta(s), path.eta_s(s), path.eta_ss(s))[:3]
        )
        lo = (-f_max - b * x - c) / a
        hi = (f_max - b * x - c) / a
        return float(np.where(a > 0, lo, hi).max()), float(np.where(a > 0, hi, lo).min())

    def backward(_tau, y):
        return [-y[1], -u_range(y[0], y[1] ** 2)[0]]

    def forward(_t, y):
        return [y[1], u_range(y[0], y[1] ** 2)[1]]

    def at_start(_tau, y):
        return y[0]

    def on_mvc(_tau, y):
        lo, hi = u_range(y[0], y[1] ** 2)
        return hi - lo

    at_start.terminal = on_mvc.terminal = True
    tol = {"rtol": 1e-10, "atol": 1e-12, "max_step": 1e-3}
    rb = solve_ivp(
        backward, [0, 10], [1.0, 0.0], dense_output=True, events=[at_start, on_mvc], **tol
    )
    tau = np.linspace(0.0, rb.t[-1], 20001)
    s_b, sd_b = rb.sol(tau)
    order = np.argsort(s_b)

    def meets(_t, y):
        return y[1] - np.interp(y[0], s_b[order], sd_b[order])

    meets.terminal = True
    meets.direction = 1
    rf = solve_ivp(forward, [0, 10], [0.0, 0.0], events=meets, **tol)
    assert rf.t_events[0].size == 1, "forward and backward curves do not meet"
    s_switch = rf.y_events[0][0][0]
    return float(rf.t_events[0][0] + np.interp(s_switch, s_b[order], tau[order]))


def test_duration_converges_in_gridpoints_to_the_phase_plane_optimum(robot, line):
    reference = phase_plane_duration(robot, line, F_MAX)
    grids = (50, 100, 200, 400, 800)
    T = np.array(
        [retime(robot, line, {"f_max": F_MAX}, n, samples=201, check=False).duration for n in grids]
    )
    err = (T - reference) / reference
    assert np.all(err > -1e-4), f"toppra beats the optimum: relative errors {err}"
    assert np.all(np.diff(err) < 0), f"error does not fall with the gridpoints: {err}"
    ratios = err[1:] / err[:-1]
    assert np.all(ratios < 0.7), f"error does not halve per doubling (ratios {ratios})"
    assert err[-1] < TOL_CONVERGED, f"800 gridpoints: {100 * err[-1]:.3f} % from {reference} s"


#: docs/retime.md's convergence table: toppra's duration along the line at each number of
#: gridpoints (samples=201, no check) [ms], each within one unit of its last digit.
CONVERGENCE_MS = {50: "162.665", 100: "160.244", 200: "158.935", 400: "158.238",
                  800: "157.871", 1600: "157.680"}  # fmt: skip
#: Its table at 200 gridpoints: peak |f_i| [N], peak |q_i_d| [m/s], and the switch from
#: acceleration to braking (s [-], t [ms]).
PEAK_F_200 = ("300.0", "242.1", "196.8")
PEAK_QD_200 = ("2.69", "0.75", "0.38")
SWITCH_200 = ("0.82", "142.9")
#: The curved path of notebook 05 at |f_i| <= 300 N, |q_i_d| <= 1 m/s, 500 gridpoints:
#: duration [ms] and each active limit's share of the time [%].
CURVE_MS = "136.4"
CURVE_SHARES = {"f1": "61", "q1_d": "23", "q3_d": "11", "f3": "5"}


def _stated(value: float, stated: str, what: str) -> None:
    unit = 10.0 ** -(len(stated.split(".")[1]) if "." in stated else 0)
    assert abs(value - float(stated)) <= unit, f"{what}: recomputed {value:.6g}, stated {stated}"


def test_retime_md_figures(robot, line, curve, paper_result):
    """docs/retime.md's convergence table, its Richardson estimate, the table of the
    paper's path at 200 gridpoints and the curved path's figures."""
    ms = 1e3
    T = {
        n: retime(robot, line, {"f_max": F_MAX}, n, samples=201, check=False).duration
        for n in CONVERGENCE_MS
    }
    for n, stated in CONVERGENCE_MS.items():
        _stated(ms * T[n], stated, f"duration at {n} gridpoints [ms]")
    _stated(ms * (2 * T[1600] - T[800]), "157.49", "Richardson 2T(1600) - T(800) [ms]")
    tr = paper_result.trajectory
    f = np.column_stack([tr.extra[f"f{i + 1}"] for i in range(robot.m)])
    q_d = np.column_stack([tr.extra[f"q{i + 1}_d"] for i in range(robot.m)])
    for i in range(robot.m):
        _stated(float(np.abs(f[:, i]).max()), PEAK_F_200[i], f"peak |f{i + 1}| [N]")
        _stated(float(np.abs(q_d[:, i]).max()), PEAK_QD_200[i], f"peak |q{i + 1}_d| [m/s]")
    k = int(np.argmax(tr.extra["s_dd"] < 0))  # the first braking sample
    _stated(float(tr.extra["s"][k]), SWITCH_200[0], "s at the switch")
    _stated(ms * float(tr.t[k]), SWITCH_200[1], "t at the switch [ms]")
    assert np.all(f[:k, 0] < 0) and np.all(f[k:, 0] > 0), "f1 not -f_max, then +f_max"
    assert paper_result.active_fraction()["f1"] > 0.99, "f1 is not the active limit throughout"
    r = retime(robot, curve, {"f_max": F_MAX, "q_d_max": 1.0}, gridpoints=500)
    _stated(ms * r.duration, CURVE_MS, "the curved path's duration [ms]")
    shares = r.active_fraction()
    for name, stated in CURVE_SHARES.items():
        _stated(100 * shares[name], stated, f"share of {name} active [%]")


def test_trajectory_path_gives_the_line_duration(robot, line, paper_result):
    path = GeometricPath.from_trajectory(paper_trajectory(201), by="arclength")
    r = retime(robot, path, {"f_max": F_MAX}, gridpoints=200)
    assert abs(r.duration - paper_result.duration) < 1e-4 * paper_result.duration


def test_unreachable_pose_on_the_path_is_a_pose_error(robot):
    far = GeometricPath.from_waypoints([[0.03, 0.0, 0.0], [0.2, 0.0, 0.0], [0.05, 0.1, 0.0]])
    with pytest.raises(PoseError, match=r"unreachable|singular"):
        retime(robot, far, {"f_max": F_MAX})


def test_force_limit_below_the_static_load_is_a_clear_solve_error(robot, line):
    static = np.abs(robot.static_forces(line.eta(np.linspace(0, 1, 51)))).max()
    with pytest.raises(SolveError, match="static load") as info:
        retime(robot, line, {"f_max": 0.9 * static})
    assert "f_max" in str(info.value) and "N" in str(info.value)


def test_retime_command_writes_the_solve_columns(tmp_path):
    from pmplan.cli import main

    # The columns of pmplan solve's trajectory.csv for the 2PUR-PSR, written out.
    solve_columns = (
        "t", "z", "theta", "phi", "z_d", "theta_d", "phi_d", "z_dd", "theta_dd", "phi_dd",
        "x", "y", "q1", "q2", "q3", "q1_d", "q2_d", "q3_d", "f1", "f2", "f3",
    )  # fmt: skip
    out = tmp_path / "rt"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        assert main(["retime", str(PROBLEM), "--out", str(out), "--gridpoints", "100"]) == 0
    with open(out / "trajectory.csv") as fh:
        header = next(csv.reader(fh))
    assert tuple(header) == solve_columns
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "Ok" and summary["max_usage"] <= 1 + LIMIT_RTOL
    assert (out / "retime.png").stat().st_size > 10_000
    # An existing output is kept without --force.
    assert main(["retime", str(PROBLEM), "--out", str(out)]) == 2


#: The min-time OCP on the same path and toppra agree within this (the issue's 1 %).
TOL_PLANNER = 1e-2
#: Collocation intervals of the path-constrained OCP (measured: 158.28 ms at 200 intervals,
#: 0.30 % above toppra's 157.80 ms at 1000 gridpoints; 4 s).
PLANNER_INTERVALS = 200
#: Largest dense-grid limit violation accepted from the free-path OCP [-] (see the test).
FREE_PATH_OVERSHOOT = 1e-2
IPOPT_OK = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
#: docs/retime.md's table: the OCP on the path per number of intervals [ms], the free-path
#: OCP at the file's 50 intervals [ms] and its dense-grid overshoot [% of f_max].
PLANNER_MS = {50: "160.74", 100: "159.09", 200: "158.28"}
FREE_PATH_MS = "149.39"
FREE_PATH_OVERSHOOT_PCT = "0.72"
#: Their differences to toppra at 1000 gridpoints [%] (the free path's: to one digit).
PLANNER_VS_TOPPRA_PCT = {50: "1.87", 100: "0.82", 200: "0.30"}
FREE_VS_TOPPRA_PCT = "-5.3"


@pytest.mark.slow  # a full solve (kept under 10 min for the fast suite; CI runs slow)
def test_planner_on_the_same_path_agrees_and_the_free_path_is_no_slower():
    """Min-time OCP with eta = path(s) (s a state) vs toppra; the OCP with the path free."""
    import dataclasses

    import pmplan

    solve, load_problem = pmplan.solve, pmplan.load_problem
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        base = load_problem(PROBLEM)
    problem = dataclasses.replace(
        base, transcription=dataclasses.replace(base.transcription, intervals=PLANNER_INTERVALS)
    )
    toppra_T = retime(problem.robot, problem.path, problem.limits, 1000).duration
    on_path = solve(problem)
    assert on_path.success, f"path-constrained OCP failed: {on_path.status}"
    rel = abs(on_path.duration - toppra_T) / toppra_T
    assert rel < TOL_PLANNER, (
        f"OCP on the path: {on_path.duration:.6f} s vs toppra {toppra_T:.6f} s ({100 * rel:.2f} %)"
    )
    # docs/retime.md's table: the OCP on the path at 50, 100 and 200 intervals [ms]
    _stated(1e3 * on_path.duration, PLANNER_MS[PLANNER_INTERVALS], "OCP on the path [ms]")
    _stated(100 * rel, PLANNER_VS_TOPPRA_PCT[PLANNER_INTERVALS], "OCP on the path vs toppra [%]")
    for n in (50, 100):
        coarse = solve(
            dataclasses.replace(
                base, transcription=dataclasses.replace(base.transcription, intervals=n)
            )
        )
        _stated(1e3 * coarse.duration, PLANNER_MS[n], f"OCP on the path, {n} intervals [ms]")
        pct = 100 * (coarse.duration / toppra_T - 1)
        _stated(pct, PLANNER_VS_TOPPRA_PCT[n], f"{n} intervals vs toppra [%]")
    # The free path: its own verification may flag a force overshoot between collocation
    # points of a fraction of a percent (measured 0.72 % at 50 intervals); such an overshoot
    # buys at most about half as much time, far less than the margin asserted here.
    free = solve(dataclasses.replace(base, path=None), raise_on_failure=False)
    assert free.status in IPOPT_OK, f"free-path OCP failed: {free.status}"
    overshoot = free.verification.max_limit_violation
    assert overshoot <= FREE_PATH_OVERSHOOT, f"free-path OCP exceeds a limit by {overshoot:.4f}"
    _stated(1e3 * free.duration, FREE_PATH_MS, "the free-path OCP [ms]")
    _stated(100 * overshoot, FREE_PATH_OVERSHOOT_PCT, "the free path's overshoot [%]")
    _stated(100 * (free.duration / toppra_T - 1), FREE_VS_TOPPRA_PCT, "free path vs toppra [%]")
    assert free.duration * (1 + FREE_PATH_OVERSHOOT) <= toppra_T, (
        f"the free path ({free.duration:.6f} s) is not faster than the retimed line "
        f"({toppra_T:.6f} s) by more than its overshoot {overshoot:.4f} could explain"
    )


def _problem_file(tmp_path: Path, path_lines: str, f_max: float) -> Path:
    robot_file = preset_path("paper").as_posix()
    text = (
        f'robot = "{robot_file}"\n'
        f"[path]\n{path_lines}\ngridpoints = 200\n"
        '[horizon]\nduration = "free"\n[objective]\ntime = 1.0\n'
        f"[limits]\nf_max = {f_max}\n"
    )
    out = tmp_path / "problem.toml"
    out.write_text(text)
    return out


def test_retime_command_on_a_trajectory_csv_path(tmp_path, paper_result):
    """[path] trajectory = CSV of (49): its path is the line, so is its minimum time."""
    from pmplan.cli import main
    from pmplan.io.csvfile import write_csv

    write_csv(tmp_path / "paper49.csv", paper_trajectory(301).columns())
    problem = _problem_file(tmp_path, 'trajectory = "paper49.csv"', F_MAX)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        assert main(["retime", str(problem), "--out", str(tmp_path / "out")]) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert abs(summary["duration_s"] - paper_result.duration) < 1e-4 * paper_result.duration


def test_retime_command_reports_a_static_load_failure(tmp_path, capsys):
    """Ends holdable at 200 N, the middle of the path is not: exit 1 and a one-line reason."""
    from pmplan.cli import main

    waypoints = "waypoints = [[0.06, 0.0, 0.0], [0.022, -0.16, -0.16], [0.06, 0.1, 0.1]]"
    problem = _problem_file(tmp_path, waypoints, 200.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        status = main(["retime", str(problem), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 1, err
    assert "static load" in err and "f_max = 200 N" in err, err
    assert not (tmp_path / "out").exists(), "a failed retiming must not leave an output"
