"""The 3-PRS's derived model against the Exudyn multibody engine.

The engine's model is built from the 3-PRS's declaration alone (pmplan.crosscheck:
seven rigid bodies of ``mechanism.bodies``, posed by ``robot.fn.bodies``, the nine
declared joints P, R, S as generic joints, gravity); the sliders are driven along
their rails by prescribed q(t) and the actuator forces are the drives' Lagrange
multipliers. pmplan's forces come from the model derived by CasADi's AD
(pmplan.model.derive), so this checks the derivation too. Figures in docs/crosscheck.md.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from cli_run import check_result_dir, run

import pmplan.crosscheck as cc
from pmplan import Robot
from pmplan.analysis.reactions import joint_reactions
from pmplan.io.csvfile import read_csv
from pmplan.motion.trajectory import quintic

pytest.importorskip("exudyn")

#: The motion of the check: a rest-to-rest quintic inside the 3-PRS's workspace
#: (z in [0.33, 0.48] m, theta, phi in [-0.3, 0.3] rad) [m, rad, rad], over DURATION [s].
START = np.array([0.36, -0.1, 0.05])
END = np.array([0.44, 0.15, -0.1])
DURATION = 0.5
#: Actuator forces of pmplan and of the engine agree within this fraction of the peak |f|
#: (default engine step 1.25 ms): docs/crosscheck.md's 1.26e-5 (measured 1.258e-5) and
#: the CLI's 1.4e-5.
FORCE_TOL_REL = 3e-5
#: Halving the step divides the difference by about 4 (h^2): docs/crosscheck.md's "3.99
#: per halving" (measured 3.989).
H2_RATIO = (3.9, 4.1)
#: The engine's platform follows pmplan's eta [m, rad]: docs/crosscheck.md's 7.6e-7
#: (measured 7.59e-7).
TRACKING_TOL = 2.5e-6
#: Engine joint reactions against pmplan's (Newton-Euler of the declared joints), as a
#: fraction of each joint's peak force or moment (a joint that carries none: exactly 0):
#: docs/crosscheck.md's 1.2e-5 of the peak force and 4.4e-5 of the peak moment (measured
#: 1.23e-5, R2, and 4.3e-5, P1).
REACTION_FORCE_TOL_REL = 3e-5
REACTION_MOMENT_TOL_REL = 1e-4
#: Forward check (h = 0.1 ms): platform position [m] and rotation [rad] within these:
#: docs/crosscheck.md's 1.7e-8 m and 2.6e-6 rad (measured 1.66e-8 m, 2.58e-6 rad).
FORWARD_POS_TOL = 5e-8
FORWARD_ANG_TOL = 8e-6
#: docs/crosscheck.md's peak |f| [N] and max |f_engine - f| per actuator [N] at 1.25 ms,
#: each within one unit of its last digit.
PEAK = "28.52"
DIFF_PER_ACTUATOR = ("0.00024", "0.00036", "0.00024")


@pytest.fixture(scope="module")
def robot() -> Robot:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return Robot.preset("prs")


@pytest.fixture(scope="module")
def traj():
    return quintic(np.linspace(0.0, DURATION, 201), START, END, DURATION, ("z", "theta", "phi"))


@pytest.fixture(scope="module")
def inverse(robot, traj):
    """Engine inverse dynamics at the default step (1.25 ms) and at half of it."""
    base = cc.EngineSettings()
    return [
        cc.engine_inverse_dynamics(robot, traj, base.with_changes(step=h))
        for h in (2 * base.step, base.step)
    ]


def test_dof_and_no_redundant_constraint(robot):
    """The 3-PRS is not over-constrained: 3 DOF and no redundant constraint at seeded
    random poses of its workspace (Exudyn's SVD count of the declared joints)."""
    ws = robot.params.workspace
    rng = np.random.default_rng(5)
    for eta in rng.uniform(ws.lower, ws.upper, (3, robot.n)):
        out = cc.model_dof(robot, eta)
        assert out["degreeOfFreedom"] == robot.n, f"eta={eta}: {out}"
        assert out["redundantConstraints"] == 0, f"eta={eta}: {out}"
    assert cc.comparable_joints(robot) == tuple(
        j.name for j in robot.mechanism.joints(robot.params)
    )
    with pytest.raises(ValueError, match="has: none"):
        cc.model_dof(robot, ws.centre, "v")


def test_forces_agree_and_converge_as_h2(inverse):
    """Within FORCE_TOL_REL of the peak at the default step; the difference falls by
    about 4 when the step halves (the engine's O(h^2) error, not a model error)."""
    coarse, fine = inverse
    ratio = coarse.rel_max_diff / fine.rel_max_diff
    print(
        f"\n3-PRS: peak {fine.peak:.3f} N; |f_engine - f| / peak = {coarse.rel_max_diff:.3e} "
        f"(h = {coarse.settings.step:g} s), {fine.rel_max_diff:.3e} (h = {fine.settings.step:g} s)"
        f"; ratio {ratio:.3f}"
    )
    assert fine.rel_max_diff < FORCE_TOL_REL, (
        f"forces differ by {fine.rel_max_diff:.3g} of peak {fine.peak:.3g} N"
    )
    assert H2_RATIO[0] < ratio < H2_RATIO[1], f"not h^2: ratio {ratio:.3f}"
    assert fine.f_engine.shape == (fine.t.size, 3) and np.isclose(fine.t[-1], DURATION)
    assert abs(fine.peak - float(PEAK)) <= 0.01, f"peak |f| {fine.peak:.4g} N, stated {PEAK}"
    diff = np.abs(fine.f_engine - fine.f_model).max(axis=0)
    for i, stated in enumerate(DIFF_PER_ACTUATOR):
        assert abs(diff[i] - float(stated)) <= 1e-5, f"f{i + 1}: {diff[i]:.3g} N, stated {stated}"


def test_engine_platform_follows_the_plan(inverse):
    """Sliders on pmplan's q(t): the engine's platform has pmplan's eta."""
    r = inverse[1]
    dev = np.abs(r.eta_engine - r.eta_plan).max(axis=0)
    assert dev.max() < TRACKING_TOL, f"engine eta deviates by {dev} [m, rad, rad]"


def test_reactions_agree_with_pmplan_reactions(robot, traj, inverse):
    """Every joint's reaction from the engine's multipliers equals pmplan's Newton-Euler
    of the declared joints (the 3-PRS is statically determinate)."""
    r = inverse[1]
    motion = cc.Motion(traj)
    states = [motion(t) for t in r.t]
    W = joint_reactions(robot, *(np.array([s[k] for s in states]) for k in range(3)))
    lines = []
    tols = {"force": REACTION_FORCE_TOL_REL, "moment": REACTION_MOMENT_TOL_REL}
    for j, (F, M) in r.reactions.items():
        for what, got, want in (("force", F, W[j][:, :3]), ("moment", M, W[j][:, 3:])):
            peak = np.abs(want).max()
            diff = np.abs(got - want).max()
            lines.append(f"{j} {what}: {diff:.3g} of {peak:.3g}")
            assert diff <= tols[what] * peak, f"{j} {what}: {lines[-1]}"
    print("\n3-PRS reactions, max diff of peak: " + "; ".join(lines))


def test_forward_check_follows_plan(robot, traj):
    """pmplan's forces on the free sliders: the engine's platform follows the plan."""
    r = cc.engine_forward_check(robot, traj)
    print(
        f"\n3-PRS forward drift {r.max_pos_error:.3g} m, {r.max_ang_error:.3g} rad "
        f"(h = {r.settings.step:g} s)"
    )
    assert r.max_pos_error < FORWARD_POS_TOL, f"drift {r.max_pos_error:.3g} m"
    assert r.max_ang_error < FORWARD_ANG_TOL, f"drift {r.max_ang_error:.3g} rad"
    assert r.closure.max() < 1e-8, f"loop closure: {r.closure.max():.3g}"


def test_cli_runs_on_prs(tmp_path, capsys):
    """``pmplan crosscheck --robot prs``: its default motion, columns named by the
    mechanism, within the tolerance."""
    out = tmp_path / "cc"
    res = run(["crosscheck", "--robot", "prs", "--out", out], capsys).check()
    assert res.status == 0, res.err
    assert "largest difference" in res.out
    summary = check_result_dir(out)
    print(f"\npmplan crosscheck --robot prs: {summary['rel_max_diff']:.3e} of peak")
    assert summary["rel_max_diff"] < FORCE_TOL_REL, summary
    cols = read_csv(out / "crosscheck.csv")
    assert list(cols) == ["t", "f1", "f2", "f3", "f1_engine", "f2_engine", "f3_engine"]
    assert (out / "crosscheck.png").stat().st_size > 10_000
