"""The planner: shipped problems solved and verified, bounds reached, failures reported.

Independent references: the static force at the boundary poses (a lower bound of
any trajectory's peak force), the paper's quintic through the model, the model
re-evaluated on the solution's dense grid, and convergence under refinement.
"""

from __future__ import annotations

import dataclasses
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import pmplan
from pmplan.cli import main as cli_main
from pmplan.errors import SolveError, VerificationError
from pmplan.motion.trajectory import paper_trajectory, quintic
from pmplan.planning.problem_file import load_problem

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"

#: The min-peak solution must come within this fraction of the static bound.
PEAK_BOUND_TOL = 5e-3
#: The default min-force solution lies at least this fraction below the quintic's integral.
MIN_FORCE_GAIN = 0.02
#: Force-minimizing problems: objective change between 20 and 50 intervals (relative).
MESH_TOL = 5e-3
#: An optimum IPOPT reports at pmplan's tol = 1e-6 moves at most this much (relative) when
#: the tolerance is tightened 100x (TIGHT_TOL): it is converged, not a stop on the way.
CONVERGED_REL = 1e-3
#: The 100x tighter tolerance of the convergence checks.
TIGHT_TOL = 1e-8
#: Limits on the dense grid: at most this relative violation.
LIMIT_TOL = 5e-3
#: The initial guess against the quintic at 20 intervals, relative to the span.
GUESS_TOL = 2e-3
#: Boundary states of the dense trajectory: absolute tolerance (SI).
BOUNDARY_TOL = 1e-7

warnings.filterwarnings("ignore", category=pmplan.mechanisms.PhysicalConsistencyWarning)

_SOLVED: dict[str, pmplan.planning.planner.Result] = {}


#: IPOPT's monotone barrier update (pmplan's default is the adaptive one)
MONOTONE = {"mu_strategy": "monotone"}


def solved(name: str) -> tuple[pmplan.planning.problem.Problem, pmplan.planning.planner.Result]:
    """Each shipped problem solved once per test session."""
    problem = load_problem(PROBLEMS / f"{name}.toml")
    if name not in _SOLVED:
        _SOLVED[name] = pmplan.solve(problem)
    return problem, _SOLVED[name]


def check_limits_and_boundaries(problem, result):
    """Re-evaluate forces, q, q_d with the model on the dense grid; check every limit."""
    traj = result.trajectory
    robot = problem.robot
    lim = problem.limits
    f = robot.actuation_forces(traj.eta, traj.eta_d, traj.eta_dd)
    # The NLP's own force polynomial (its values at the collocation points, interpolated)
    # against the model on the dense grid: what the transcription optimized is the model.
    from pmplan.planning.planner import _default_extra, dense_samples
    from pmplan.planning.transcription import build

    if result.raw is not None and problem.design is None:
        N = result.raw.X.shape[1]  # the intervals the result was solved at
        tr = dataclasses.replace(problem.transcription, intervals=N, continuation=())
        at_n = dataclasses.replace(problem, transcription=tr)
        nlp = build(at_n, extra=_default_extra(at_n))
        _, e, ed, edd, f_nlp = dense_samples(nlp, result.raw, problem.verify.refine)
        f_model = robot.actuation_forces(e, ed, edd)
        peak = max(float(np.max(np.abs(f_model))), 1.0)
        gap = float(np.max(np.abs(f_nlp - f_model))) / peak
        assert gap <= problem.verify.force_tol, f"NLP forces off the model by {gap:.2e} of the peak"
    np.testing.assert_allclose(traj.eta[[0, -1]], [problem.start.eta, problem.end.eta],
                               atol=BOUNDARY_TOL, err_msg="the dense grid's ends")  # fmt: skip
    span = lim.eta_upper - lim.eta_lower
    assert np.all(traj.eta >= lim.eta_lower - LIMIT_TOL * span), "below the workspace box"
    assert np.all(traj.eta <= lim.eta_upper + LIMIT_TOL * span), "above the workspace box"
    if lim.f_max is not None:
        worst = np.max(np.abs(f) / lim.f_max)
        assert worst <= 1 + LIMIT_TOL, f"|f| exceeds f_max by {worst - 1:.2e} (relative)"
    q_d = robot.actuator_velocities(traj.eta, traj.eta_d)
    if lim.q_d_max is not None:
        assert np.max(np.abs(q_d) / lim.q_d_max) <= 1 + LIMIT_TOL, "|q_d| exceeds q_d_max"
    q = np.asarray(robot.fn.ik(eta=traj.eta.T)["q"]).T
    if lim.q_lower is not None:
        slack = LIMIT_TOL * (lim.q_upper - lim.q_lower)
        assert np.all(q >= lim.q_lower - slack), "stroke: q below q_lower"
        assert np.all(q <= lim.q_upper + slack), "stroke: q above q_upper"
    for k, b in ((0, problem.start), (-1, problem.end)):
        np.testing.assert_allclose(traj.eta[k], b.eta, atol=BOUNDARY_TOL, err_msg="boundary eta")
        np.testing.assert_allclose(traj.eta_d[k], b.eta_d, atol=1e-6, err_msg="boundary eta_d")
        np.testing.assert_allclose(traj.eta_dd[k], b.eta_dd, atol=1e-4, err_msg="boundary eta_dd")


@pytest.mark.parametrize("path", sorted(PROBLEMS.glob("*.toml")), ids=lambda p: p.name)
def test_every_shipped_problem_loads(path):
    problem = load_problem(path)
    assert problem.objective, "no objective"
    robot = problem.robot
    assert robot.mechanism.length_scale(robot.params) > 0, f"{path.name}: no length scale"
    robot.check_poses(np.vstack([problem.start.eta, problem.end.eta]))


def test_min_peak_force_reaches_the_static_bound():
    problem, result = solved("paper_min_peak_force")
    robot = problem.robot
    bound = max(
        np.max(np.abs(robot.static_forces(problem.start.eta))),
        np.max(np.abs(robot.static_forces(problem.end.eta))),
    )
    peak = float(np.max(result.peak_forces))
    assert peak >= bound * (1 - 1e-9), f"peak {peak} N below the static bound {bound} N?"
    assert peak <= bound * (1 + PEAK_BOUND_TOL), (
        f"peak {peak:.3f} N not within {PEAK_BOUND_TOL:.1%} of the static bound {bound:.3f} N"
    )
    check_limits_and_boundaries(problem, result)


def _quintic_forces(problem) -> tuple[np.ndarray, np.ndarray]:
    """(f (2001, 3) [N], t (2001,) [s]): the paper's quintic (49) through the problem's robot."""
    tr = paper_trajectory(2001)
    return problem.robot.actuation_forces(tr.eta, tr.eta_d, tr.eta_dd), tr.t


def test_min_force_beats_the_paper_quintic():
    """The default problem: less integral of f^T f than the quintic, within its envelope
    (peak jerk, and a peak force not above the quintic's)."""
    problem, result = solved("paper_min_force")
    f, t = _quintic_forces(problem)
    quintic_l2 = float(np.trapezoid(np.sum(f**2, axis=1), t))
    quintic_peak = float(np.max(np.abs(f)))
    print(f"integral f^T f dt: quintic (49) {quintic_l2:.1f}, optimum {result.force_l2:.1f} N^2 s")
    assert result.force_l2 < (1 - MIN_FORCE_GAIN) * quintic_l2, (
        f"optimum {result.force_l2:.1f} not below the quintic's {quintic_l2:.1f} N^2 s"
    )
    peak = float(np.max(result.peak_forces))
    assert peak <= quintic_peak, f"peak {peak:.2f} N above the quintic's {quintic_peak:.2f} N"
    check_limits_and_boundaries(problem, result)


def _unregularized(problem):
    """The problem without its jerk and force limits (ill-posed for force_l2)."""
    return dataclasses.replace(
        problem, limits=dataclasses.replace(problem.limits, eta_ddd_max=None, f_max=None)
    )


def _at(problem, intervals: int):
    tr = dataclasses.replace(problem.transcription, intervals=intervals)
    return dataclasses.replace(problem, transcription=tr)


@pytest.mark.parametrize(
    "name", ["paper_min_force", "physical_min_force", "paper_min_force_jerk_limited"]
)
def test_force_minimizing_problems_converge_with_the_mesh(name):
    problem = load_problem(PROBLEMS / f"{name}.toml")
    coarse, fine = (pmplan.solve(_at(problem, n)) for n in (20, 50))
    change = abs(coarse.objective - fine.objective) / abs(fine.objective)
    print(f"{name}: objective {coarse.objective:.6f} / {fine.objective:.6f} at 20 / 50 intervals")
    assert change < MESH_TOL, (
        f"{name}: objective moves {change:.2%} between 20 and 50 intervals "
        f"({coarse.terms} / {fine.terms})"
    )
    check_limits_and_boundaries(problem, fine)


def test_min_time_holds_force_limit_and_is_bang_bang():
    problem, result = solved("paper_min_time")
    check_limits_and_boundaries(problem, result)
    f = result.f
    assert 0.02 < result.duration < 0.5, f"duration {result.duration} s"
    # A time optimum keeps some force limit nearly active almost everywhere.
    near = np.max(np.abs(f), axis=1) >= 0.95 * problem.limits.f_max[0]
    assert near.mean() > 0.8, f"a force limit is active only {near.mean():.0%} of the time"
    # The quintic of the same duration violates the limit (it is a different motion).
    tr = quintic(result.trajectory.t, problem.start.eta, problem.end.eta, result.duration)
    fq = problem.robot.actuation_forces(tr.eta, tr.eta_d, tr.eta_dd)
    assert np.max(np.abs(fq)) > problem.limits.f_max[0], "quintic of the same duration fits?"


def test_physical_preset_problem_with_strokes_and_speeds():
    problem, result = solved("physical_min_force")
    check_limits_and_boundaries(problem, result)
    assert problem.limits.q_d_max is not None and problem.limits.q_lower is not None


def test_min_deformation_lowers_the_deformation():
    from pmplan.analysis.reactions import deformation

    problem, result = solved("paper_min_deformation")
    check_limits_and_boundaries(problem, result)
    _, ref = solved("paper_min_force")
    l3 = problem.robot.params.geometry.l3

    def integral(traj):
        d = deformation(problem.robot, traj.eta, traj.eta_d, traj.eta_dd, problem.compatibility)
        delta2 = np.sum((d.deflection / l3) ** 2, axis=1) + np.sum(d.twist**2, axis=1)
        return float(np.trapezoid(delta2, traj.t))

    mine, other = integral(result.trajectory), integral(ref.trajectory)
    assert mine < other, f"deformation integral {mine:.3e} not below min-force's {other:.3e}"


def _tight(problem, intervals: int | None = None, **ipopt):
    """problem at tol = TIGHT_TOL (the file's other options kept), at ``intervals``."""
    tr = problem.transcription
    tr = dataclasses.replace(tr, intervals=intervals or tr.intervals,
                             ipopt={**tr.ipopt, "tol": TIGHT_TOL, **ipopt})  # fmt: skip
    return dataclasses.replace(problem, transcription=tr)


def _ipopt(problem, **ipopt):
    """problem solved by IPOPT (not pmplan's default "auto"), with the options ipopt
    added to the file's."""
    tr = problem.transcription
    tr = dataclasses.replace(tr, solver="ipopt", ipopt={**tr.ipopt, **ipopt})
    return dataclasses.replace(problem, transcription=tr)


def _moved(a, b) -> float:
    return abs(a.objective - b.objective) / abs(b.objective)


def test_min_deformation_is_converged_at_the_default_tolerance():
    # the shipped problem solved as shipped (pmplan's default solver, the condensed SQP
    # here), and by IPOPT at its default tolerance, against IPOPT at a 100x tighter one
    # (without the jerk limit, as before, IPOPT's 0.1593 against 0.1356 at 20 intervals)
    problem, result = solved("paper_min_deformation")
    by_ipopt = pmplan.solve(_ipopt(problem))
    tight = pmplan.solve(_ipopt(_tight(problem)))
    print(f"paper_min_deformation: {result.objective:.6f} as shipped "
          f"({result.raw.stats.get('backend')}), IPOPT {by_ipopt.objective:.6f} at tol 1e-6, "
          f"{tight.objective:.6f} at {TIGHT_TOL:g} ({result.iterations} / "
          f"{by_ipopt.iterations} / {tight.iterations} iterations)")  # fmt: skip
    for label, r in (("as shipped", result), ("IPOPT", by_ipopt)):
        assert _moved(r, tight) < CONVERGED_REL, (
            f"paper_min_deformation {label}: objective {r.objective:.6f} at pmplan's "
            f"tolerance, IPOPT's {tight.objective:.6f} at {TIGHT_TOL:g}: stopped before it"
        )


@pytest.mark.slow
def test_min_deformation_converges_at_50_intervals_and_with_the_mesh():
    problem, coarse = solved("paper_min_deformation")
    fine = pmplan.solve(_at(problem, 50))
    runs = {
        "IPOPT": pmplan.solve(_ipopt(_at(problem, 50))),
        "IPOPT, monotone barrier": pmplan.solve(_ipopt(_at(problem, 50), mu_strategy="monotone")),
    }
    tight = pmplan.solve(_ipopt(_tight(problem, 50)))
    print(f"paper_min_deformation at 50 intervals: {fine.objective:.6f} as shipped "
          f"({fine.raw.stats.get('backend')}, {fine.iterations} iterations), "
          + ", ".join(f"{k} {r.objective:.6f} ({r.iterations})" for k, r in runs.items())
          + f", IPOPT at {TIGHT_TOL:g}: {tight.objective:.6f} ({tight.iterations}); "
          f"20 intervals: {coarse.objective:.6f}")  # fmt: skip
    for label, r in {"as shipped": fine, **runs}.items():
        assert _moved(r, tight) < CONVERGED_REL, (
            f"50 intervals, {label}: {r.objective:.6f}, IPOPT at {TIGHT_TOL:g}: "
            f"{tight.objective:.6f}"
        )
    assert _moved(coarse, fine) < MESH_TOL, (
        f"objective {coarse.objective:.6f} / {fine.objective:.6f} at 20 / 50 intervals"
    )
    check_limits_and_boundaries(problem, fine)


@pytest.mark.slow
def test_min_deformation_without_the_jerk_limit_is_ill_posed():
    # what problems/README.md ("Why the limits") says of the problem without its limits,
    # solved by IPOPT: the optimum's jerk grows and its objective falls as the mesh is
    # refined (each converged, tol 1e-9), far from the guess in the scaled variables, and
    # tol = 1e-6 stops on the way (with the monotone barrier the file then had; with the
    # adaptive one the runs end elsewhere, not converged at 20 intervals)
    shipped = load_problem(PROBLEMS / "paper_min_deformation.toml")
    problem = _ipopt(_unregularized(shipped), mu_strategy="monotone")
    runs = {n: pmplan.solve(_tight(problem, n, tol=1e-9, max_iter=3000), raise_on_failure=False)
            for n in (10, 20)}  # fmt: skip
    early = pmplan.solve(_at(problem, 20), raise_on_failure=False)
    limit = shipped.limits.eta_ddd_max
    # the peak jerk in multiples of the shipped limit (the quintic's peak jerk)
    jerk = {n: float(np.max(np.abs(r.raw.U).max(axis=1) / limit)) for n, r in runs.items()}
    obj = {n: r.objective for n, r in runs.items()}
    far = float(np.max(np.abs(runs[20].raw.w)))
    print(f"without the limits: objective {obj}, peak jerk {jerk} x the quintic's, peak force "
          f"{float(np.max(runs[20].peak_forces)):.0f} N, iterations "
          f"{ {n: r.iterations for n, r in runs.items()} }, largest scaled variable {far:.3g}; "
          f"at tol 1e-6 and 20 intervals {early.objective:.4f}")  # fmt: skip
    assert all(r.status == "Solve_Succeeded" for r in runs.values()), "not converged"
    assert obj[20] < 0.5 * obj[10], f"objective {obj} does not fall with the mesh"
    assert jerk[10] > 10 and jerk[20] > 2 * jerk[10], f"peak jerk {jerk}: not growing"
    assert far > 100, f"the optimum within {far:.3g} scales of zero: scaled as the guess"
    assert early.objective > 1.05 * obj[20], f"tol 1e-6 converged there: {early.objective}"


def _energy(result) -> float:
    """The integral of sum_i |f_i q_i_d| dt on the dense grid [J] (trapezoidal)."""
    tr = result.trajectory
    p = sum(np.abs(tr.extra[f"f{i}"] * tr.extra[f"q{i}_d"]) for i in (1, 2, 3))
    return float(np.trapezoid(p, tr.t))


def test_energy_and_weighted_sum_objectives():
    problem, by_force = solved("paper_min_force")
    by_energy = pmplan.solve(dataclasses.replace(problem, objective={"energy": 1.0}))
    check_limits_and_boundaries(problem, by_energy)
    e_f, e_e = _energy(by_force), _energy(by_energy)
    print(f"energy: min-force solution {e_f:.3f} J, min-energy solution {e_e:.3f} J")
    assert e_e < e_f, f"min-energy {e_e:.4f} J not below the min-force solution's {e_f:.4f} J"
    both = pmplan.solve(dataclasses.replace(problem, objective={"force_l2": 1.0, "energy": 1.0}))
    # a weighted sum lies between the two optima in each term
    assert both.force_l2 >= by_force.force_l2 * (1 - 1e-3), "weighted sum beats min-force"
    assert _energy(both) >= e_e * (1 - 1e-2), "weighted sum beats min-energy"


def test_min_peak_deformation_lowers_the_peak():
    from pmplan.analysis.reactions import deformation

    problem, by_force = solved("paper_min_force")
    peak_problem = dataclasses.replace(problem, objective={"deformation_peak": 1.0})
    result = pmplan.solve(peak_problem)
    check_limits_and_boundaries(problem, result)
    l3 = problem.robot.params.geometry.l3

    def peak(res):
        tr = res.trajectory
        d = deformation(problem.robot, tr.eta, tr.eta_d, tr.eta_dd, "energy")
        return float(max(np.max(np.abs(d.deflection / l3)), np.max(np.abs(d.twist))))

    assert peak(result) < peak(by_force), "min-peak deformation does not lower the peak"


def test_jerk_limited_min_force_is_well_posed():
    """With the jerk bounded the optimum converges fast, and lies between the unbounded
    optimum on the same grid (fewer constraints: a lower bound) and the quintic."""
    problem = _unregularized(load_problem(PROBLEMS / "paper_min_force.toml"))
    unbounded = pmplan.solve(problem)
    limited = load_problem(PROBLEMS / "paper_min_force_jerk_limited.toml")
    values = []
    for n in (20, 50):
        tr = dataclasses.replace(limited.transcription, intervals=n)
        r = pmplan.solve(dataclasses.replace(limited, transcription=tr))
        check_limits_and_boundaries(limited, r)
        t, acc = r.trajectory.t, r.trajectory.eta_dd
        jerk = np.diff(acc, axis=0) / np.diff(t)[:, None]  # exact: eta_dd is piecewise linear
        assert np.all(np.abs(jerk) <= limited.limits.eta_ddd_max * (1 + 1e-6)), "jerk limit"
        values.append(r.force_l2)
    assert abs(values[1] - values[0]) / values[1] < 1e-2, f"not converged: {values}"
    tr = paper_trajectory(2001)
    f = problem.robot.actuation_forces(tr.eta, tr.eta_d, tr.eta_dd)
    quintic_l2 = float(np.trapezoid(np.sum(f**2, axis=1), tr.t))
    assert problem.transcription.intervals == limited.transcription.intervals == 20
    assert unbounded.force_l2 <= values[0] * (1 + 1e-6), (values, unbounded.force_l2)
    assert values[1] <= quintic_l2, (values, quintic_l2)


def test_objective_converges_with_refinement():
    """Halving the interval length roughly halves the change of the objective (first
    order: the optimum starts with a boundary layer in the jerk, resolved by the grid)
    for the force-minimizing problem without its jerk and force limits."""
    problem = _unregularized(load_problem(PROBLEMS / "paper_min_force.toml"))
    # Without its limits the problem has nearby local optima: the adaptive barrier
    # (the default) lands in a 1.7 % worse one at 20 intervals (13,333 vs 13,109 N^2 s);
    # the monotone barrier follows the same branch on every mesh.
    tr = problem.transcription
    problem = dataclasses.replace(
        problem, transcription=dataclasses.replace(tr, ipopt={**tr.ipopt, **MONOTONE})
    )
    values = []
    for n in (10, 20, 40):
        tr = dataclasses.replace(problem.transcription, intervals=n)
        values.append(
            pmplan.solve(dataclasses.replace(problem, transcription=tr)).terms["force_l2"]
        )
    d1, d2 = values[0] - values[1], values[1] - values[2]
    print(f"force_l2 at 10 / 20 / 40 intervals: {values} N^2 s")
    assert d1 > 0 and d2 > 0, f"refinement does not lower the objective monotonically: {values}"
    assert d2 < 0.7 * d1, f"the objective does not settle: {values}"
    # Richardson: the limit lies within the next expected step of the finest value.
    ratio = d1 / d2
    limit = values[2] - d2 / (ratio - 1)
    assert abs(values[2] - limit) / limit < 0.05, f"extrapolated limit {limit} far from {values}"
    # a higher degree on the same grid changes the objective less than refining does
    tr = dataclasses.replace(problem.transcription, intervals=20, degree=4)
    v4 = pmplan.solve(dataclasses.replace(problem, transcription=tr)).terms["force_l2"]
    assert abs(v4 - values[1]) < d1, f"degree 4 moves the objective by {v4 - values[1]}"


def test_ipopt_failure_is_a_failure(tmp_path):
    problem = load_problem(PROBLEMS / "infeasible_too_fast.toml")
    with pytest.raises(SolveError, match="IPOPT did not succeed") as exc:
        pmplan.solve(problem)
    assert not exc.value.result.success
    out = tmp_path / "out"
    rc = cli_main(
        ["solve", str(PROBLEMS / "infeasible_too_fast.toml"), "--out", str(out), "--quiet"]
    )
    assert rc == 1, "an infeasible problem must exit non-zero"
    assert not out.exists(), "a failed solve wrote output"
    assert not list(tmp_path.iterdir()), "a failed solve left temporary files"


def test_verification_failure_is_a_failure(tmp_path):
    problem = load_problem(PROBLEMS / "paper_min_peak_force.toml")
    strict = dataclasses.replace(problem.verify, force_tol=0.0)
    with pytest.raises(VerificationError, match="verification failed"):
        pmplan.solve(dataclasses.replace(problem, verify=strict))


def test_cli_solve_writes_the_documented_outputs(tmp_path, capsys):
    src = PROBLEMS / "paper_min_peak_force.toml"
    text = src.read_text()
    # 10 intervals: at 8 the degenerate min-peak optimum may leave the box between points
    text = text.replace("intervals = 20", "intervals = 10")
    prob = tmp_path / "p.toml"
    prob.write_text(text)
    out = tmp_path / "res"
    assert cli_main(["solve", str(prob), "--out", str(out), "--quiet"]) == 0
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    expected = (
        "t z theta phi z_d theta_d phi_d z_dd theta_dd phi_dd x y q1 q2 q3 q1_d q2_d q3_d f1 f2 f3"
    ).split()
    deformation = ["deflection1", "deflection2", "twist1", "twist2"]
    assert header == expected + deformation, f"trajectory.csv columns {header}"
    summary = json.loads((out / "summary.json").read_text())
    for key in ("status", "objective", "peak_abs_force_N", "force_l2_N2s", "duration_s",
                "iterations", "build_time_s", "solve_time_s", "verification"):  # fmt: skip
        assert key in summary, f"summary.json lacks {key}"
    assert (out / "solution.png").stat().st_size > 1000
    # existing results are not overwritten without --force
    assert cli_main(["solve", str(prob), "--out", str(out), "--quiet"]) == 2
    assert "exists" in capsys.readouterr().err


def test_the_nlp_can_be_inspected_before_solving_and_starts_from_the_quintic():
    from pmplan.planning.transcription import build

    problem = load_problem(PROBLEMS / "paper_min_force.toml")
    nlp = build(problem)
    N, d = problem.transcription.intervals, problem.transcription.degree
    assert nlp.n_variables > 9 * N * (d + 1), "fewer variables than the collocation states"
    assert nlp.n_constraints > 9 * N * d, "fewer constraints than the collocation equations"
    assert nlp.lbx.shape == nlp.ubx.shape == nlp.x0.shape
    assert np.all(nlp.lbx <= nlp.x0) and np.all(nlp.x0 <= nlp.ubx), "guess outside bounds"
    parts = nlp.unpack(nlp.x0)
    E = np.asarray(parts[4]).T  # eta at the points of the initial guess
    T = float(parts[0])
    times = []
    for k in range(N):
        times += [(k + tau) * T / N for tau in nlp.tau[:d]]  # Radau: tau_d is the next tau_0
    times.append(T)
    ref = quintic(np.array(times), problem.start.eta, problem.end.eta, T)
    # The guess is the piecewise-constant-jerk motion nearest to the quintic that
    # satisfies the collocation equations exactly (pmplan.planning.guess): O(h^3) away.
    span = np.abs(problem.end.eta - problem.start.eta)
    dev = float(np.max(np.abs(E[: len(times)] - ref.eta) / span))
    assert dev < GUESS_TOL, f"the initial guess is {dev:.2e} of the span from the quintic"
