"""The Replanner: one build, re-solves from moved boundary states and shorter durations
give the optimum of solving each moved problem from scratch with pmplan.solve."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

import pmplan
from pmplan.errors import ConfigError, SolveError
from pmplan.mechanisms.pur_psr.params import PhysicalConsistencyWarning
from pmplan.motion.trajectory import Trajectory
from pmplan.planning.problem import BoundaryState
from pmplan.planning.problem_file import load_problem
from pmplan.planning.replan import INFEASIBLE_STATUSES as INFEASIBLE

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
#: a re-plan's SI objective terms against pmplan.solve of the same problem (relative;
#: both converge to IPOPT's tol = 1e-6 from different starting points)
SAME_OPTIMUM = 1e-4
#: a boundary change of 2 mm in z and 1 degree in theta
DELTA_END = np.array([-0.002, np.radians(-1.0), 0.0])
#: the same after a receding-horizon step: the warm start from the shifted plan and the
#: cold start from the quintic end in optima 0.09 % apart (the jerk-limited problem is
#: not convex); the issue's "same optimum" is within 0.1 %
SAME_OPTIMUM_RH = 1e-3
#: boundary states reached by the re-planned trajectory [m, rad]
END_TOL = 1e-9

warnings.filterwarnings("ignore", category=PhysicalConsistencyWarning)


def _problem(name: str, intervals: int = 20) -> pmplan.Problem:
    problem = load_problem(PROBLEMS / f"{name}.toml")
    tr = dataclasses.replace(problem.transcription, intervals=intervals, continuation=())
    return dataclasses.replace(problem, transcription=tr)


def _same_terms(a: pmplan.Result, b: pmplan.Result, what: str, tol: float = SAME_OPTIMUM) -> None:
    for k, v in b.terms.items():
        assert abs(a.terms[k] - v) <= tol * abs(v), f"{what}: {k} {a.terms[k]} vs {v}"


@pytest.fixture(scope="module")
def replanner() -> pmplan.Replanner:
    return pmplan.Replanner(_problem("paper_min_force_jerk_limited"))


def test_first_solve_is_the_problem_solved_directly(replanner: pmplan.Replanner) -> None:
    first = replanner.solve()
    direct = pmplan.solve(replanner.problem)
    assert first.success and first.verification.passed
    # Not the same NLP (the re-planner's interval lengths H are variables fixed by bounds):
    # on this non-convex problem the two reach optima 1.1e-4 apart (measured), within the
    # issue's "same optimum" of 0.1 %.
    _same_terms(first, direct, "first re-plan", SAME_OPTIMUM_RH)
    assert first.n_variables == direct.n_variables + replanner.problem.transcription.intervals, (
        "the re-planner's NLP should differ only by the interval lengths H"
    )


def test_moved_end_pose_gives_the_cold_optimum(replanner: pmplan.Replanner) -> None:
    p = replanner.problem
    end = BoundaryState(p.end.eta + DELTA_END)
    if replanner.last is None:
        replanner.solve()
    again = replanner.solve(end=end)
    cold = pmplan.solve(dataclasses.replace(p, end=end))
    _same_terms(again, cold, "re-plan after an end-pose change")
    np.testing.assert_allclose(again.trajectory.eta[-1], end.eta, atol=END_TOL,
                               err_msg="re-plan: end pose")  # fmt: skip
    assert again.build_time == 0.0, "a re-plan rebuilt the NLP"


def test_receding_horizon_step_from_a_disturbed_state(replanner: pmplan.Replanner) -> None:
    """Re-plan 10 ms later from a disturbed state over the remaining time, warm-started
    from the shifted plan: the same optimum as solving that problem from scratch."""
    p = replanner.problem
    plan = replanner.last if replanner.last is not None else replanner.solve()
    plan = replanner.solve(end=p.end)  # back to the problem as given
    step = 0.010
    tr = plan.trajectory
    keep = tr.t >= step - 1e-12
    shifted = Trajectory(tr.t[keep] - step, tr.eta[keep], tr.eta_d[keep], tr.eta_dd[keep])
    at = [np.array([np.interp(step, tr.t, v[:, i]) for i in range(3)])
          for v in (tr.eta, tr.eta_d, tr.eta_dd)]  # fmt: skip
    start = BoundaryState(at[0] + np.array([1e-4, np.radians(0.05), 0.0]), at[1], at[2])
    T = float(p.horizon.duration or 0.0) - step
    r = replanner.solve(start=start, duration=T, initial_guess=shifted)
    cold = pmplan.solve(dataclasses.replace(p, start=start, horizon=pmplan.Horizon(duration=T)))
    _same_terms(r, cold, "receding-horizon re-plan", SAME_OPTIMUM_RH)
    assert abs(r.duration - T) < 1e-12, f"re-plan duration {r.duration} s, asked {T} s"
    np.testing.assert_allclose(r.trajectory.eta[0], start.eta, atol=END_TOL,
                               err_msg="re-plan: start pose")  # fmt: skip


def test_bad_requests_are_clear_errors(replanner: pmplan.Replanner) -> None:
    T = float(replanner.problem.horizon.duration or 0.0)
    with pytest.raises(ConfigError, match=r"horizon\.duration"):
        replanner.solve(duration=2 * T)
    with pytest.raises(ConfigError, match="end.eta|unreachable|workspace"):
        replanner.solve(end=BoundaryState(np.array([0.5, 0.0, 0.0])))
    free = pmplan.Replanner(_problem("paper_min_time", 8))
    with pytest.raises(ConfigError, match="free"):
        free.solve(duration=0.2)


def test_a_failed_replan_is_an_error_and_keeps_the_last_plan() -> None:
    rp = pmplan.Replanner(_problem("paper_min_force_jerk_limited", 10))
    good = rp.solve()
    T = float(rp.problem.horizon.duration or 0.0)
    with pytest.raises(SolveError):  # far too short for the force and jerk limits
        rp.solve(duration=0.05 * T)
    assert rp.last is good, "a failed re-plan replaced the last good plan"


# ------------------------------------------------------------ start relaxation
#: the relaxed NLP's optimum of a feasible re-plan against the unrelaxed one's, from the
#: same guess, both to IPOPT's tol = RELAX_IPOPT_TOL (relative, SI objective terms): the
#: exact penalty leaves it unchanged (at pmplan's tol = 1e-6 the two stop 1.7e-5 apart)
EXACT_PENALTY = 1e-7
RELAX_IPOPT_TOL = 1e-10
#: the relaxation's scaled L1 norm above the continuous analytic minimum (relative): the
#: penalty's trade with the objective (rho = 1e3 against multipliers below 1) and IPOPT's
#: tol; below it only by what the collocation lets the motion dip out of the box between
#: its points (the lower bound is computed with the dip the dense grid shows)
RELAX_ABOVE_MINIMUM = 1e-3
#: the analytic lower bound's accuracy (relative): the plan's dip sampled every 50 us
#: (its depth known to about 6e-9 rad: 6e-7 of the velocity), the bound's maximum over
#: 20,000 times, IPOPT's bound relaxation (the jerk reaches its limit times 1 + 1e-8)
BOUND_GRID = 1e-6
#: the outward start acceleration of phi at its lower bound [rad/s^2] (jerk limit
#: 670 rad/s^3: the motion would leave the box for 3 a / (2 j) = 45 ms)
PHI_DD_OUT = -20.0


@pytest.fixture(scope="module")
def relaxing() -> pmplan.Replanner:
    p = _problem("paper_min_force_jerk_limited", 10)
    tr = dataclasses.replace(p.transcription, ipopt={"tol": RELAX_IPOPT_TOL})
    return pmplan.Replanner(dataclasses.replace(p, transcription=tr))


def test_relaxation_of_a_feasible_replan_is_exact(relaxing: pmplan.Replanner) -> None:
    """Exact penalty: with the relaxed NLP solved directly (relax = "always"), a feasible
    re-plan has the optimum of the unrelaxed one, nothing moved; and rho exceeds the
    start components' multipliers (the condition of exactness)."""
    rp = relaxing
    rp.relax, rp.last = "never", None
    plain = rp.solve()
    rp.relax, rp.last = "always", None
    relaxed = rp.solve()
    rp.relax = "on_failure"
    assert relaxed.success and relaxed.relaxation is None, (
        f"a feasible re-plan was relaxed: {relaxed.relaxation}"
    )
    assert not relaxed.verification.start_relaxation, "a feasible re-plan reports a relaxation"
    _same_terms(relaxed, plain, "relaxed NLP of a feasible re-plan", EXACT_PENALTY)
    assert plain.raw is not None
    idx = rp.nlp.layout["X"].start + np.arange(3, 9)
    lam = float(np.max(np.abs(plain.raw.lam_x[idx])))
    assert lam < rp.penalty, f"start multipliers {lam:.3g} not below rho = {rp.penalty:g}"


def _v_min(a: float, j: float, eps: float) -> float:
    """The least start velocity into the box [rad/s] from its bound with the outward
    acceleration a < 0 [rad/s^2], jerk at most j [rad/s^3] inward, for the motion
    v t + a t^2 / 2 + j t^3 / 6 to stay above -eps (the fastest return: any motion with
    a smaller jerk lies below it); eps = 0: 3 a^2 / (8 j)."""
    t = np.linspace(0.0, 3.0 * abs(a) / j, 20001)[1:]
    need = (-eps - a * t**2 / 2 - j * t**3 / 6) / t  # v t + ... >= -eps at every t
    return max(float(np.max(need)), 0.0)


def _lowest(x0: np.ndarray, jerks: np.ndarray, h: float) -> float:
    """The lowest position of the chain (p, p_d, p_dd) = x0 driven by the piecewise-
    constant jerks (one per interval of length h [s]), integrated exactly and sampled
    every h / 1000 (the plan's motion between the dense grid's points)."""
    tau = np.linspace(0.0, h, 1001)
    p, v, a = (float(c) for c in x0)
    low = p
    for u in jerks:
        pos = p + v * tau + a * tau**2 / 2 + u * tau**3 / 6
        low = min(low, float(pos.min()))
        p, v, a = pos[-1], v + a * h + u * h**2 / 2, a + u * h
    return low


def test_an_infeasible_start_relaxes_to_the_nearest_feasible_one(
    relaxing: pmplan.Replanner,
) -> None:
    """phi at its lower bound, at rest, accelerating outward: no motion within the jerk
    limit stays in the box. The re-plan relaxes the start's phi_d / phi_dd by the L1
    norm (scaled) of the analytic minimum, reports it, and verifies from there."""
    rp = relaxing
    p = rp.problem
    i_phi = 2
    acc = np.zeros(3)
    acc[i_phi] = PHI_DD_OUT
    eta = p.start.eta.copy()  # -10 deg: 0.47 mrad inside the box of +-0.175 rad
    eta[i_phi] = p.limits.eta_lower[i_phi]
    start = BoundaryState(eta, np.zeros(3), acc)
    with pytest.raises(SolveError, match="did not succeed"):
        rp.relax = "never"
        try:
            rp.solve(start=start)
        finally:
            rp.relax = "on_failure"
    r = rp.solve(start=start)
    rel = r.relaxation
    assert rel is not None and rel.verified, f"not relaxed and verified: {r.status}, {rel}"
    assert not r.success and not r.verification.passed, "a relaxed plan reported as passed"
    assert r.verification.start_relaxation == rel.changes
    assert r.verification.max_limit_violation <= p.verify.limit_tol, (
        f"the relaxed plan violates {r.verification.worst_limit}: "
        f"{r.verification.max_limit_violation:.3g}"
    )
    np.testing.assert_allclose(r.trajectory.eta_d[0], rel.planned.eta_d, atol=1e-9)
    np.testing.assert_allclose(r.trajectory.eta_dd[0], rel.planned.eta_dd, atol=1e-9)
    np.testing.assert_allclose(r.trajectory.eta[0], start.eta, atol=END_TOL,
                               err_msg="the pose was moved")  # fmt: skip
    assert set(rel.changes) <= {"phi_d", "phi_dd"}, f"moved {rel.changes}"
    assert rel.units.get("phi_d", "rad/s") == "rad/s"
    # the analytic minimum of the scaled L1 change: move a to a + da (da in [0, |a|]) and
    # v to v_min(a + da); eps: how far the plan dips below the bound on the dense grid
    j = float(p.limits.eta_ddd_max[i_phi])
    s_v, s_a = rp.nlp.scales.x[3 + i_phi], rp.nlp.scales.x[6 + i_phi]
    assert r.raw is not None
    x0 = [rel.planned.eta[i_phi], rel.planned.eta_d[i_phi], rel.planned.eta_dd[i_phi]]
    h = r.duration / p.transcription.intervals
    low = _lowest(np.array(x0), r.raw.U[i_phi], h)
    eps = max(float(p.limits.eta_lower[i_phi] - low), 0.0)

    def l1(e: float) -> float:  # convex in da
        cost = lambda da: da / s_a + _v_min(PHI_DD_OUT + da, j, e) / s_v  # noqa: E731
        best = minimize_scalar(cost, bounds=(0.0, abs(PHI_DD_OUT)), method="bounded",
                               options={"xatol": 1e-10})  # fmt: skip
        return min(float(best.fun), cost(0.0))

    lower, analytic = l1(eps), l1(0.0)
    assert lower * (1 - BOUND_GRID) <= rel.scaled_l1 <= analytic * (1 + RELAX_ABOVE_MINIMUM), (
        f"relaxation {rel.scaled_l1:.6g} (scaled L1; {rel.describe()}) against the analytic "
        f"minimum {analytic:.6g} (with the plan's dip {eps:.2g} rad out of the box: {lower:.6g})"
    )
    assert rp.last is r, "a verified relaxed plan did not become the last plan"


@pytest.mark.slow
def test_disturbed_receding_horizon_replans_do_not_fail() -> None:
    """benchmarks/bench_planner.py --sections rh, disturbed (its seed): 39 re-plans, of
    which four are infeasible from their clipped start with relax = "never"; with the
    default every re-plan returns a plan, the relaxed ones verified from their start."""
    p = _problem("paper_min_force_jerk_limited", 20)
    rp = pmplan.Replanner(p)
    prev = rp.solve()
    T, step, t_now = float(p.horizon.duration or 0.0), 0.010, 0.0
    rng = np.random.default_rng(0)
    fails, relaxed, plans = [], [], 0
    while T - t_now - step > 0.1:
        tr = prev.trajectory
        keep = tr.t >= step - 1e-12
        shifted = Trajectory(tr.t[keep] - step, tr.eta[keep], tr.eta_d[keep], tr.eta_dd[keep])
        t_now += step
        at = [np.array([np.interp(step, tr.t, v[:, i]) for i in range(3)])
              for v in (tr.eta, tr.eta_d, tr.eta_dd)]  # fmt: skip
        eta = at[0] + 0.1 * rng.normal(size=3) * np.array([1e-3, np.radians(1), np.radians(1)])
        start = BoundaryState(np.clip(eta, p.limits.eta_lower, p.limits.eta_upper), at[1], at[2])
        r = rp.solve(start=start, duration=T - t_now, initial_guess=shifted,
                     raise_on_failure=False)  # fmt: skip
        plans += 1
        if r.relaxation is not None:
            relaxed.append(r)
        elif not r.success:
            fails.append((round(t_now, 3), r.status))
        prev = r if r.success or r.relaxation is not None else prev
    assert plans == 39 and not fails, f"failed re-plans {fails} of {plans}"
    assert relaxed, "no re-plan needed relaxing: the benchmark's infeasible starts are gone"
    for r in relaxed:
        rel = r.relaxation
        assert rel is not None and rel.verified and rel.first_status in INFEASIBLE, rel
        assert r.verification.max_limit_violation <= p.verify.limit_tol, r.verification


def test_control_md_replanning_example_runs_and_relaxes(monkeypatch: pytest.MonkeyPatch) -> None:
    """docs/control.md's re-planning example, run as written from the repository's root:
    a feasible measured start re-plans as a plan; phi on its bound accelerating out of
    the box relaxes, and describe() says what the page says ("phi_d +0.213 rad/s")."""
    root = PROBLEMS.parent
    text = (root / "docs" / "control.md").read_text()
    section = text[text.index("## Re-planning in the loop") :]
    code = section[section.index("```python\n") + len("```python\n") :]
    code = code[: code.index("```")]
    monkeypatch.chdir(root)
    namespace: dict = {}
    exec(compile(code, "control.md", "exec"), namespace)
    plan = namespace["plan"]
    assert not plan.success and plan.relaxation is not None, "the second start did not relax"
    assert plan.relaxation.verified, "the relaxed plan did not verify from its relaxed start"
    said = plan.relaxation.describe()
    assert said.startswith("phi_d +0.213 rad/s"), f"describe() gives {said!r}, the page another"
