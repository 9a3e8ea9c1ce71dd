"""pmplan's closed-form dynamics against the Exudyn multibody engine (paper Fig. 3).

The engine's model (pmplan.crosscheck) is built from the mechanism's declaration
(bodies, body poses, joints) and shares nothing with pmplan's NOC dynamics: seven
rigid bodies, the joints of docs/model.md (the redundant constraints removed at B2),
gravity; the sliders are driven by prescribed motion and the actuator forces are the
drives' Lagrange multipliers. Figures measured with these tests are in
docs/crosscheck.md; the 3-PRS's are in tests/test_crosscheck_prs.py.
"""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import pmplan
import pmplan.crosscheck as cc
from pmplan import Robot
from pmplan.io.csvfile import read_csv
from pmplan.model.presets import preset_path
from pmplan.motion.trajectory import PAPER_END, PAPER_START, paper_trajectory, quintic

ROOT = Path(__file__).resolve().parents[1]
PRESETS = ("paper", "physical")

#: Actuator forces of pmplan and of the engine agree within this fraction of the peak |f|
#: at the default step (1.25 ms). Holds the claim "1.0e-5 of the peak force along (49)"
#: (README; docs/crosscheck.md: paper 1.02e-5, physical 1.07e-5; the moving start 1.2e-5),
#: measured 1.015e-5 / 1.070e-5, moving start 1.24e-5, seeded random motions <= 1.8e-5.
FORCE_TOL_REL = 3e-5
#: The same at h = 2.5 ms (``pmplan crosscheck --step 2.5e-3``): docs/crosscheck.md's
#: convergence table gives 4.06e-5 there (measured 4.062e-5).
COARSE_FORCE_TOL_REL = 1.2e-4
#: Generalized-alpha (rho_inf = 0.5) at h = 0.625 ms, whole run and t > 0.1 s: the table
#: gives 9.4e-4 and 1.6e-6 (measured 9.38e-4, 1.59e-6).
GENALPHA_TOL_REL = 3e-3
GENALPHA_LATE_TOL_REL = 5e-6
#: Forward check: platform position [m] and rotation [rad] within these of the plan
#: (docs/crosscheck.md's test bound, 0.1 mm and 0.1 deg; the paper preset at 0.1 ms:
#: measured 0.0534 mm, 0.0267 deg).
FORWARD_POS_TOL = 1e-4
FORWARD_ANG_TOL = np.radians(0.1)
#: The same on the physical preset (measured 0.00408 mm, 0.000316 deg).
FORWARD_TOL_PHYSICAL = (1e-5, np.radians(1e-3))
#: The engine's platform pose turned into eta: off pmplan's pose by [m] (measured 1.1e-9).
FORWARD_CLOSURE_TOL = 3e-9
#: The engine's platform follows the plan's eta when the sliders follow pmplan's q [m, rad]:
#: docs/crosscheck.md's "2e-6" (measured 2.12e-6 along (49), moving start 2.12e-6).
TRACKING_TOL = 6e-6
#: Newton-Euler residual of slider 3 and link 3 with the engine's reactions [N, N m]:
#: docs/crosscheck.md's "to 1e-5 N, N m" (measured 8.4e-6).
NEWTON_EULER_TOL = 3e-5
#: Limb-3 reactions of the engine and of pmplan.analysis.reactions, fraction of the peak:
#: docs/crosscheck.md's "to 1.6e-5 of their peaks on both presets" (measured 1.6e-5).
REACTION_TOL_REL = 5e-5
#: Two splits of the redundancy: actuator forces and limb-3 forces agree to this fraction
#: of their peaks: the link split (trapezoidal) measured 8.9e-11 and 4.6e-10
#: (docs/crosscheck.md's "1e-10 of the peak"), the plain revolute joint (genalpha) 1.18e-6
#: and 8.5e-7 ("1.2e-6").
SPLIT_TOL_REL = {"link": 1.5e-9, "revolute": 3.5e-6}
#: Halving the step must divide the difference by about 4 (h^2): accepted ratio range
#: (the forward check's drift).
H2_RATIO = (3.0, 5.0)
#: The trapezoidal inverse dynamics' difference "falls by exactly 4.00 per halving of h"
#: (docs/crosscheck.md; measured 4.002 and 3.998).
INVERSE_H2_RATIO = (3.9, 4.1)
#: Limb 3's joints, whose reactions do not depend on the split of the redundancy: the
#: engine's (declared) name -> pmplan.analysis.reactions' name.
LIMB3 = {"P3": "P3", "S3": "A3", "R3": "B3"}
#: A declared point stays fixed in its body: its body-axes coordinates vary by less [m].
RIGID_TOL = 1e-12


def _robot(preset: str) -> Robot:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the paper preset's triangle-inequality warning
        return Robot.preset(preset)


@pytest.fixture(scope="module", params=PRESETS)
def preset(request):
    return request.param


@pytest.fixture(scope="module")
def robots():
    return {p: _robot(p) for p in PRESETS}


@pytest.fixture(scope="module")
def inverse(robots):
    """Engine inverse dynamics along (49), default settings, both presets."""
    traj = paper_trajectory(401)
    return {p: cc.engine_inverse_dynamics(robots[p], traj) for p in PRESETS}


# --------------------------------------------------------------------- model
def test_pmplan_imports_without_exudyn():
    """Every module of pmplan.crosscheck imports without exudyn; using the engine names it."""
    code = (
        "import sys, importlib, pkgutil; sys.modules['exudyn'] = None\n"
        "import pmplan, pmplan.cli, pmplan.crosscheck\n"
        "for m in pkgutil.iter_modules(pmplan.crosscheck.__path__):\n"
        "    importlib.import_module('pmplan.crosscheck.' + m.name)\n"
        "pmplan.cli.build_parser()\n"
        "assert not pmplan.crosscheck.exudyn_available()\n"
        "try:\n"
        "    pmplan.crosscheck.backend.load_exudyn()\n"
        "except pmplan.crosscheck.CrosscheckError as e:\n"
        "    print('ok', e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0 and out.stdout.startswith("ok"), out.stderr


def test_motion_interpolation_is_exact_for_a_quintic():
    """The quintic Hermite interpolant of 7 samples of (49) is (49) itself."""
    motion = cc.Motion(paper_trajectory(7))
    t = np.random.default_rng(7).uniform(0.0, 0.5, 40)
    exact = quintic(t, PAPER_START, PAPER_END, 0.5)
    for k, tk in enumerate(t):
        for got, want, name in zip(
            motion(tk),
            (exact.eta, exact.eta_d, exact.eta_dd),
            ("eta", "eta_d", "eta_dd"),
            strict=True,
        ):
            np.testing.assert_allclose(got, want[k], atol=1e-9, err_msg=f"{name} at t={tk}")


def test_dof_and_no_redundant_constraint(robots, preset):
    """With the B2 joint relaxed, Exudyn's SVD count gives n = 3 DOF and no redundancy."""
    ws = robots[preset].params.workspace
    rng = np.random.default_rng(3)
    for eta in rng.uniform(
        0.8 * ws.lower + 0.2 * ws.centre, 0.8 * ws.upper + 0.2 * ws.centre, (3, 3)
    ):
        out = cc.model_dof(robots[preset], eta)
        assert out["degreeOfFreedom"] == robots[preset].n, f"{preset} at eta={eta}: {out}"
        assert out["redundantConstraints"] == 0, f"{preset} at eta={eta}: {out}"


def test_declared_points_are_fixed_in_their_bodies(robots, preset):
    """The engine places each joint centre on its bodies once, from the declared pose at
    t0: the declaration must keep every joint point fixed in both bodies' axes (a rigid
    body) over the workspace, and joint axes fixed in the body they belong to."""
    robot = robots[preset]
    ws = robot.params.workspace
    rng = np.random.default_rng(11)
    poses = [cc.body_poses(robot, e) for e in rng.uniform(ws.lower, ws.upper, (5, robot.n))]
    for j in robot.mechanism.joints(robot.params):
        for body in (j.body_a, j.body_b):
            if body == "base" or j.type == "P":
                continue
            local = np.array([cc.local_points(p, body, j.point) for p in poses])
            spread = np.abs(local - local[0]).max()
            assert spread < RIGID_TOL, f"{preset}: {j.point} moves in {body} by {spread:.3g} m"
        # (axis, the body it is fixed in): an R axis in both bodies, a U axis in its own
        fixed = []
        if j.type == "R":
            fixed = [(j.axes[0], j.body_a), (j.axes[0], j.body_b)]
        elif j.type == "U":
            fixed = [(j.axes[0], j.body_a), (j.axes[1], j.body_b)]
        for name, body in fixed:
            local = np.array(
                [p.axes[name] if body == "base" else p.rot[body].T @ p.axes[name] for p in poses]
            )
            spread = np.abs(local - local[0]).max()
            assert spread < RIGID_TOL, f"{preset}: axis {name} turns in {body} by {spread:.3g}"


def test_initial_pose_closes_every_joint(robots, preset):
    """Both markers of every engine joint coincide in the initial pose (the engine's
    bodies and markers placed from the declared poses)."""
    import exudyn as exu

    ws = robots[preset].params.workspace
    rng = np.random.default_rng(11)
    for eta in rng.uniform(ws.lower, ws.upper, (4, 3)):
        traj = quintic(np.array([0.0, 1.0]), eta, eta, 1.0)
        model = cc.build_engine_model(robots[preset], cc.Motion(traj))
        model.mbs.Assemble()
        for name, (m0, m1) in model.joint_markers.items():
            p0, p1 = (
                np.asarray(model.mbs.GetMarkerOutput(m, exu.OutputVariableType.Position))
                for m in (m0, m1)
            )
            gap = np.abs(p0 - p1).max()
            assert gap < 1e-12, f"{preset} eta={eta}: joint {name} open by {gap:.3g} m"


#: The engine's initial slider rates against J_q eta_d [m/s]: the initial body velocities
#: are one-sided differences of the poses at t0 (step 1e-6 of the duration), 1.3e-7 here.
SLIDER_RATE_TOL = 1e-6


def test_force_law_reads_the_slider_state(robots, preset):
    """A ForceLaw gets the model and can read its slider state (for feedback): in the
    initial configuration of a motion that starts moving, that state is pmplan's q(eta)
    and q_d = J_q eta_d, and the law's f_i loads slider i along its rail."""
    robot = robots[preset]
    traj = quintic(np.linspace(0.1, 0.45, 141), PAPER_START, PAPER_END, 0.5)
    f_law = np.array([11.0, -7.0, 5.0])
    seen = []

    def law(t: float, model: cc.EngineModel) -> np.ndarray:
        seen.append(model.slider_state())
        return f_law

    model = cc.build_engine_model(robot, cc.Motion(traj), forces=law)
    assert model.drives == [], "a ForceLaw frees the sliders: no drives"
    model.mbs.Assemble()
    q_ik = np.asarray(robot.fn.ik(eta=traj.eta[0])["q"]).ravel()
    q_d_map = np.asarray(robot.fn.maps(eta=traj.eta[0], eta_d=traj.eta_d[0])["J_q"]) @ traj.eta_d[0]
    assert np.abs(q_d_map).min() > 1e-3, f"{preset}: the motion must start moving: {q_d_map}"
    mbs = model.mbs
    loads = {
        int(mbs.GetLoad(k)["markerNumber"]): k
        for k in range(mbs.systemData.NumberOfLoads())
        if mbs.GetLoad(k)["loadType"] == "Coordinate"
    }
    rails = [int(m) for m in model.rail_markers]
    assert sorted(loads) == sorted(rails), f"{preset}: loads on markers {sorted(loads)}"
    for i, marker in enumerate(rails):
        value = mbs.GetLoadValues(loads[marker])  # calls the law
        assert value == f_law[i], f"{preset}: slider {i + 1} loaded with {value} N"
    assert len(seen) == 3, f"{preset}: the law was called {len(seen)} times"
    for q, q_d in [*seen, model.slider_state()]:
        np.testing.assert_allclose(q, q_ik, rtol=0, atol=1e-12, err_msg=f"{preset}: q at t0")
        np.testing.assert_allclose(
            q_d, q_d_map, rtol=0, atol=SLIDER_RATE_TOL, err_msg=f"{preset}: q_d at t0"
        )


# ---------------------------------------------------------- inverse dynamics
#: docs/crosscheck.md's table along (49) at the default step: peak |f| [N], max
#: |f_engine - f| per actuator [N], relative to the peak; each within one unit of its last
#: digit.
PAPER_49_TABLE = {
    "paper": ("267.92", ("0.00272", "0.00159", "0.00077"), 1.02e-5),
    "physical": ("273.06", ("0.00292", "0.00172", "0.00069"), 1.07e-5),
}


def _stated(value: float, stated: str, what: str) -> None:
    """value within one unit of the last digit of stated ("0.0011": 1e-4; "9.4e-5": 1e-6)."""
    mantissa, _, exponent = stated.partition("e")
    digits = len(mantissa.split(".")[1]) if "." in mantissa else 0
    unit = 10.0 ** (-digits + (int(exponent) if exponent else 0))
    assert abs(value - float(stated)) <= unit, f"{what}: recomputed {value:.6g}, stated {stated}"


def test_forces_agree_along_paper_trajectory(inverse, preset):
    r = inverse[preset]
    err = np.abs(r.f_engine - r.f_model)
    peak, per_actuator, relative = PAPER_49_TABLE[preset]
    _stated(r.peak, peak, f"{preset}: peak |f| along (49) [N]")
    for i, stated in enumerate(per_actuator):
        _stated(float(err[:, i].max()), stated, f"{preset}: max |f{i + 1}_engine - f{i + 1}| [N]")
    assert abs(r.rel_max_diff - relative) <= 0.01e-5, f"{preset}: {r.rel_max_diff:.4g} of peak"
    k = np.unravel_index(np.argmax(err), err.shape)
    print(
        f"\n{preset}: max |f_engine - f| = {err.max():.3e} N = {r.rel_max_diff:.2e} of peak "
        f"{r.peak:.1f} N (h = {r.settings.step} s, {r.settings.method})"
    )
    assert r.rel_max_diff < FORCE_TOL_REL, (
        f"{preset}: forces differ by {err.max():.3g} N at t={r.t[k[0]]:.4f} s, f{k[1] + 1} "
        f"(> {FORCE_TOL_REL} of peak {r.peak:.1f} N)"
    )
    assert r.t.size == r.n_steps + 1 and np.isclose(r.t[-1], 0.5)


def test_forces_agree_along_random_motions(robots, preset):
    """Seeded random rest-to-rest quintics between workspace poses, 0.3-0.8 s."""
    ws = robots[preset].params.workspace
    rng = np.random.default_rng(2024)
    lo = 0.9 * ws.lower + 0.1 * ws.centre
    hi = 0.9 * ws.upper + 0.1 * ws.centre
    for _ in range(3):
        a, b = rng.uniform(lo, hi), rng.uniform(lo, hi)
        T = float(rng.uniform(0.3, 0.8))
        traj = quintic(np.linspace(0.0, T, 121), a, b, T)
        r = cc.engine_inverse_dynamics(robots[preset], traj)
        print(f"\n{preset}: {a} -> {b} in {T:.3f} s: {r.rel_max_diff:.3e} of peak {r.peak:.1f} N")
        assert r.rel_max_diff < FORCE_TOL_REL, (
            f"{preset}: {a} -> {b} in {T:.3f} s: forces differ by {r.rel_max_diff:.3g} of peak"
        )
        assert np.abs(r.eta_engine - r.eta_plan).max() < TRACKING_TOL


def test_trajectory_starting_in_motion(robots):
    """(49) from t = 0.1 s, moving and accelerating: the engine gets a run-in from rest
    (its initial accelerations assume drives without acceleration) and still agrees."""
    traj = quintic(np.linspace(0.1, 0.45, 141), PAPER_START, PAPER_END, 0.5)
    r = cc.engine_inverse_dynamics(robots["physical"], traj)
    assert r.t[0] == pytest.approx(0.1) and r.t[-1] == pytest.approx(0.45)
    print(f"\nmoving start: {r.rel_max_diff:.3e} of peak {r.peak:.1f} N")
    assert r.rel_max_diff < FORCE_TOL_REL, f"moving start: {r.rel_max_diff:.3g} of peak"
    assert np.abs(r.eta_engine - r.eta_plan).max() < TRACKING_TOL


def test_engine_platform_follows_the_plan(inverse, preset):
    """Sliders on pmplan's q(t): the engine's platform has pmplan's eta (kinematics check)."""
    r = inverse[preset]
    dev = np.abs(r.eta_engine - r.eta_plan).max(axis=0)
    assert dev.max() < TRACKING_TOL, f"{preset}: engine eta deviates by {dev} [m, rad, rad]"


def _limb3_newton_euler(robot, traj, res):
    """Residuals of slider 3's and link 3's Newton-Euler equations with the engine's
    limb-3 reactions, the engine's f3, and pmplan's kinematics (twists)."""
    p = robot.params
    t_, td_ = (np.asarray(v).T.reshape(-1, 7, 6) for v in robot.fn.twists(
        traj.eta.T, traj.eta_d.T, traj.eta_dd.T))  # fmt: skip
    FP, MP = res.reactions["P3"]
    FA, MA = res.reactions["S3"]
    FB, MB = res.reactions["R3"]
    worst = np.zeros(4)
    for k in range(traj.t.size):
        ps = cc.body_poses(robot, traj.eta[k])
        m = p.slider.mass
        grav = np.array([0.0, 0.0, -p.g])
        c = ps.com["slider3"]
        r1 = m * td_[k, 4, :3] - (FP[k] + [res.f_engine[k, 2], 0, 0] + m * grav - FA[k])
        r2 = MP[k] - np.cross(ps.points["A3"] - c, FA[k]) - MA[k]
        m = p.link3.mass
        c, R = ps.com["link3"], ps.rot["link3"]
        inertia = R @ np.diag(p.link3.inertia) @ R.T
        w, al = t_[k, 5, 3:], td_[k, 5, 3:]
        r3 = m * td_[k, 5, :3] - (FA[k] - FB[k] + m * grav)
        r4 = inertia @ al + np.cross(w, inertia @ w) - (
            MA[k] + np.cross(ps.points["A3"] - c, FA[k])
            - MB[k] - np.cross(ps.points["B3"] - c, FB[k])
        )  # fmt: skip
        worst = np.maximum(worst, [np.abs(r).max() for r in (r1, r2, r3, r4)])
    return worst


def test_limb3_reactions_close_newton_euler(robots, inverse, preset):
    """The engine's P3, A3, B3 reactions (converted to docs/model.md's contract) balance
    slider 3 and link 3: checks the sign and frame conversion of the multipliers."""
    traj = paper_trajectory(401)
    r = inverse[preset]
    worst = _limb3_newton_euler(robots[preset], traj, r)
    names = ("slider3 force", "slider3 moment", "link3 force", "link3 moment")
    assert worst.max() < NEWTON_EULER_TOL, (
        f"{preset}: residuals {dict(zip(names, worst, strict=True))}"
    )
    # joint contract: no moment in the S joint, none about the B3 revolute axis v
    FB, MB = r.reactions["R3"]
    v = np.array([np.asarray(robots[preset].fn.ik(eta=e)["R"])[:, 1] for e in traj.eta])
    assert np.abs(r.reactions["S3"][1]).max() == 0.0
    assert np.abs(np.einsum("ki,ki->k", MB, v)).max() < 1e-4, "B3 moment about its axis v"


#: Per preset: largest limb-3 force difference [N], largest limb-3 force [N], largest B3
#: moment difference [N m], largest B3 moment [N m] (docs/crosscheck.md).
LIMB3_FIGURES = {
    "paper": ("0.0011", "67.2", "9.4e-5", "5.92"),
    "physical": ("0.0011", "70.3", "1.0e-4", "6.22"),
}


def test_limb3_reactions_agree_with_pmplan_reactions(robots, inverse, preset):
    """P3, A3, B3 do not depend on how the redundancy is split: engine == joint_reactions."""
    from pmplan.analysis.reactions import joint_reactions

    traj = paper_trajectory(401)
    W = joint_reactions(robots[preset], traj.eta, traj.eta_d, traj.eta_dd)
    r = inverse[preset]
    lines = []
    assert set(cc.comparable_joints(robots[preset])) == set(LIMB3)
    for j, jp in LIMB3.items():
        F, M = r.reactions[j]
        for what, got, want in (("force", F, W[jp][:, :3]), ("moment", M, W[jp][:, 3:])):
            peak = np.abs(want).max()
            diff = np.abs(got - want).max()
            lines.append(f"{j} {what}: max diff {diff:.3g} of peak {peak:.3g}")
            if peak > 0:
                assert diff < REACTION_TOL_REL * peak, f"{preset} {j} {what}: {lines[-1]}"
            else:
                assert diff < 1e-9, f"{preset} {j} {what}: {lines[-1]}"
    print(f"\n{preset}: " + "; ".join(lines))
    # docs/crosscheck.md: the largest force difference of limb 3's joints and the peak
    # force, the B3 moment difference and the B3 peak moment [N, N m]
    force_diff, force_peak, moment_diff, moment_peak = LIMB3_FIGURES[preset]
    F_diff = max(np.abs(r.reactions[j][0] - W[jp][:, :3]).max() for j, jp in LIMB3.items())
    _stated(F_diff, force_diff, f"{preset}: largest limb-3 force difference [N]")
    _stated(max(np.abs(W[jp][:, :3]).max() for jp in LIMB3.values()), force_peak, "peak [N]")
    _stated(float(np.abs(r.reactions["R3"][1] - W["B3"][:, 3:]).max()), moment_diff, "B3 M")
    _stated(float(np.abs(W["B3"][:, 3:]).max()), moment_peak, f"{preset}: B3 peak moment")


def test_split_of_the_redundancy_does_not_matter(robots):
    """Another relaxed B2 joint (keeping the rotation about link 2's axis), and the plain
    revolute joint left to the engine (2 redundant constraints), give the same actuator
    forces and limb-3 reactions (same integrator compared with same integrator)."""
    robot = robots["paper"]
    traj = paper_trajectory(401)
    assert cc.model_dof(robot, traj.eta[0], "link")["redundantConstraints"] == 0
    dof = cc.model_dof(robot, traj.eta[0], "revolute")
    with pytest.raises(ValueError, match="'twist' is not a split .* 'v', 'link', 'revolute'"):
        cc.model_dof(robot, traj.eta[0], "twist")
    assert dof["degreeOfFreedom"] == 3 and dof["redundantConstraints"] == 2, dof
    pairs = {
        "link vs v (trapezoidal)": (cc.EngineSettings(), cc.EngineSettings(redundancy="link")),
        "revolute vs v (genalpha)": (
            cc.EngineSettings(method="genalpha"),
            cc.EngineSettings(method="genalpha", redundancy="revolute"),
        ),
    }
    for label, (sa, sb) in pairs.items():
        a = cc.engine_inverse_dynamics(robot, traj, sa)
        b = cc.engine_inverse_dynamics(robot, traj, sb)
        tol = SPLIT_TOL_REL[sb.redundancy]
        d = np.abs(a.f_engine - b.f_engine).max() / a.peak
        assert d < tol, f"{label}: forces differ by {d:.3g} of peak"
        for j in LIMB3:
            F = np.abs(a.reactions[j][0] - b.reactions[j][0]).max()
            F /= np.abs(a.reactions[j][0]).max()
            assert F < tol, f"{label}: {j} force differs by {F:.3g} of its peak"


# ------------------------------------------------- along the planner's solution
MIN_FORCE = ROOT / "problems" / "paper_min_force.toml"


#: Engine step along the planner's solution [s]: its jerk is piecewise constant, a
#: rougher motion than (49); at 1.25 ms the difference is 9e-5 of peak, here 2e-5.
MIN_FORCE_STEP = 6.25e-4
#: Along it, the engine's platform drifts from eta by the index-2 position drift, O(h^2):
#: docs/crosscheck.md's 7.8e-7 at 0.625 ms (measured 7.80e-7; 3.1e-6 at 1.25 ms) [m, rad].
MIN_FORCE_TRACKING_TOL = 2.5e-6
#: Forces along it at MIN_FORCE_STEP, fraction of the peak: docs/crosscheck.md's 4.13e-6
#: (paper) and 4.40e-6 (physical); measured 4.12e-6 and 4.40e-6.
MIN_FORCE_TOL_REL = 1.3e-5
#: The solution's peak |f| on each preset's engine grid [N] (docs/crosscheck.md).
MIN_FORCE_PEAK = {"paper": "265.2", "physical": "265.4"}


@pytest.fixture(scope="module")
def min_force_trajectory():
    """The dense-grid solution of problems/paper_min_force.toml (solved once, ~20 s)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = pmplan.solve(pmplan.load_problem(MIN_FORCE))
    return result.trajectory


def test_forces_agree_along_min_force_solution(robots, preset, min_force_trajectory):
    """The solution of paper_min_force (dense grid), checked with both presets' engines."""
    r = cc.engine_inverse_dynamics(
        robots[preset], min_force_trajectory, cc.EngineSettings(step=MIN_FORCE_STEP)
    )
    err = np.abs(r.f_engine - r.f_model)
    k = np.unravel_index(np.argmax(err), err.shape)
    print(
        f"\n{preset} along paper_min_force: max |f_engine - f| = {err.max():.3e} N = "
        f"{r.rel_max_diff:.2e} of peak {r.peak:.1f} N"
    )
    assert r.rel_max_diff < MIN_FORCE_TOL_REL, (
        f"{preset}: forces differ by {err.max():.3g} N at t={r.t[k[0]]:.4f} s, f{k[1] + 1}"
    )
    _stated(r.peak, MIN_FORCE_PEAK[preset], f"{preset}: peak |f| along paper_min_force [N]")
    dev = np.abs(r.eta_engine - r.eta_plan).max()
    assert dev < MIN_FORCE_TRACKING_TOL, f"{preset}: engine eta deviates by {dev:.3g}"
    coarse = cc.engine_inverse_dynamics(
        robots[preset], min_force_trajectory, cc.EngineSettings(step=2 * MIN_FORCE_STEP)
    )
    ratio = coarse.rel_max_diff / r.rel_max_diff  # docs/crosscheck.md: 4.0 (measured 3.98)
    assert INVERSE_H2_RATIO[0] < ratio < INVERSE_H2_RATIO[1], f"{preset}: ratio {ratio:.3g}"


@pytest.mark.slow
def test_forward_check_along_min_force_solution(robots, preset, min_force_trajectory):
    """Forward check along the planner's solution (h = 0.05 ms: its forces peak at 420 N)."""
    r = cc.engine_forward_check(robots[preset], min_force_trajectory, cc.EngineSettings(step=5e-5))
    print(
        f"\n{preset} along paper_min_force: forward drift {1e3 * r.max_pos_error:.4f} mm, "
        f"{np.degrees(r.max_ang_error):.4f} deg"
    )
    assert r.max_pos_error < FORWARD_POS_TOL and r.max_ang_error < FORWARD_ANG_TOL


# -------------------------------------------------------------- convergence
def test_step_and_tolerance_convergence(robots):
    """The difference shrinks as h^2 with the step and does not move with Newton's
    tolerances; generalized-alpha converges to the same forces. Reported as a table."""
    robot = robots["paper"]
    traj = paper_trajectory(401)
    rows = []
    rel = []
    for h in (2.5e-3, 1.25e-3, 6.25e-4):
        r = cc.engine_inverse_dynamics(robot, traj, cc.EngineSettings(step=h))
        rel.append(r.rel_max_diff)
        rows.append(f"trapezoidal h={h:.3e}: {r.rel_max_diff:.3e}")
    for a, b in zip(rel[:-1], rel[1:], strict=True):
        assert INVERSE_H2_RATIO[0] < a / b < INVERSE_H2_RATIO[1], f"not h^2: {rows}"
    assert rel[0] < COARSE_FORCE_TOL_REL and rel[1] < FORCE_TOL_REL, rows
    loose = cc.engine_inverse_dynamics(
        robot, traj, cc.EngineSettings(newton_rel_tol=1e-7, newton_abs_tol=1e-9)
    )
    rows.append(f"trapezoidal h=1.25e-3, Newton tol 1e-7/1e-9: {loose.rel_max_diff:.3e}")
    assert abs(loose.rel_max_diff - rel[1]) < 1e-6, f"tolerance moves the result: {rows}"
    ga = [
        cc.engine_inverse_dynamics(
            robot, traj, cc.EngineSettings(step=h, method="genalpha", spectral_radius=0.5)
        )
        for h in (1.25e-3, 6.25e-4)
    ]
    for h, r in zip((1.25e-3, 6.25e-4), ga, strict=True):
        late = r.t > 0.1
        d = np.abs(r.f_engine - r.f_model)[late].max() / r.peak
        rows.append(f"genalpha rho=0.5 h={h:.3e}: {r.rel_max_diff:.3e} (t > 0.1 s: {d:.3e})")
    # generalized-alpha: O(h) start-up transient (jerk jump at t=0), h^2 afterwards
    assert 1.6 < ga[0].rel_max_diff / ga[1].rel_max_diff < 2.5, rows
    late = ga[1].t > 0.1
    late_diff = np.abs(ga[1].f_engine - ga[1].f_model)[late].max() / ga[1].peak
    assert ga[1].rel_max_diff < GENALPHA_TOL_REL, rows
    assert late_diff < GENALPHA_LATE_TOL_REL, rows
    print("\nrelative max difference |f_engine - f| / peak:\n  " + "\n  ".join(rows))


# ------------------------------------------------------------ forward check
def test_forward_check_follows_plan(robots, preset):
    """pmplan's forces on free sliders: the engine's platform follows eta over 0.5 s."""
    r = cc.engine_forward_check(robots[preset], paper_trajectory(401))
    print(
        f"\n{preset}: forward drift {1e3 * r.max_pos_error:.4f} mm, "
        f"{np.degrees(r.max_ang_error):.4f} deg (h = {r.settings.step} s)"
    )
    pos_tol, ang_tol = (
        (FORWARD_POS_TOL, FORWARD_ANG_TOL) if preset == "paper" else FORWARD_TOL_PHYSICAL
    )
    assert r.max_pos_error < pos_tol, f"{preset}: drift {r.max_pos_error * 1e3:.4f} mm"
    assert r.max_ang_error < ang_tol, f"{preset}: drift {np.degrees(r.max_ang_error):.4f} deg"
    assert r.closure.max() < FORWARD_CLOSURE_TOL, (
        f"loop closure: platform {r.closure.max():.3g} m off pmplan's"
    )


@pytest.mark.slow
def test_forward_check_converges_as_h2(robots):
    robot = robots["paper"]
    drift = [
        cc.engine_forward_check(
            robot, paper_trajectory(401), cc.EngineSettings(step=h)
        ).max_pos_error
        for h in (2e-4, 1e-4)
    ]
    assert H2_RATIO[0] < drift[0] / drift[1] < H2_RATIO[1], f"drift {drift} not h^2"


# --------------------------------------------------------------------- CLI
def test_cli_writes_csv_plot_and_prints_largest_difference(tmp_path, capsys):
    from pmplan.cli import main

    out = tmp_path / "cc"
    assert main(["crosscheck", "--out", str(out), "--step", "2.5e-3"]) == 0
    printed = capsys.readouterr().out
    assert "largest difference" in printed
    cols = read_csv(out / "crosscheck.csv")
    assert list(cols) == ["t", "f1", "f2", "f3", "f1_engine", "f2_engine", "f3_engine"]
    f = np.column_stack([cols[f"f{i}"] for i in (1, 2, 3)])
    g = np.column_stack([cols[f"f{i}_engine"] for i in (1, 2, 3)])
    rel = np.abs(f - g).max() / np.abs(f).max()
    assert rel < COARSE_FORCE_TOL_REL, f"h = 2.5 ms: forces differ by {rel:.3g} of peak"
    assert (out / "crosscheck.png").stat().st_size > 10_000
    assert cols["t"][-1] == pytest.approx(0.5)


def test_cli_reads_a_trajectory_csv(tmp_path, capsys):
    from pmplan.cli import main
    from pmplan.io.csvfile import write_csv

    traj = quintic(np.linspace(0, 0.4, 81), [0.03, 0.0, 0.05], [0.06, 0.1, -0.05], 0.4)
    path = tmp_path / "traj.csv"
    write_csv(path, traj.columns())
    robot = tmp_path / "phys.toml"
    robot.write_text((preset_path("physical")).read_text())
    out = tmp_path / "cc"
    assert (
        main(["crosscheck", "--robot", str(robot), "--trajectory", str(path), "--out", str(out)])
        == 0
    )
    cols = read_csv(out / "crosscheck.csv")
    assert cols["t"][-1] == pytest.approx(0.4)
    f = np.column_stack([cols[f"f{i}"] for i in (1, 2, 3)])
    g = np.column_stack([cols[f"f{i}_engine"] for i in (1, 2, 3)])
    rel = np.abs(f - g).max() / np.abs(f).max()
    print(f"\ncrosscheck of a trajectory CSV (physical): {rel:.3e} of peak")
    assert rel < FORCE_TOL_REL, f"forces differ by {rel:.3g} of peak"


def test_cli_bad_arguments_are_named(tmp_path, capsys):
    from pmplan.cli import main

    assert main(["crosscheck", "--step", "0", "--out", str(tmp_path / "a")]) == 2
    assert "--step" in capsys.readouterr().err
    missing = tmp_path / "none.csv"
    assert main(["crosscheck", "--trajectory", str(missing), "--out", str(tmp_path / "b")]) == 2
    assert "none.csv" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
