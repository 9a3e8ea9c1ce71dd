"""Solve a Problem and verify the solution with the analytical model.

    result = pmplan.solve(pmplan.load_problem("problems/paper_min_force.toml"))

``solve`` builds the collocation NLP, runs IPOPT, samples the collocation
polynomials on a grid ``verify.refine`` times denser, and re-evaluates forces,
q, q_d and every limit there with the model. A solve whose IPOPT status is not
a success, or whose verification exceeds its tolerance, raises SolveError
(``exc.result`` holds the typed Result for inspection). The Result type (also of a
loaded result directory) is ``pmplan.planning.result``'s.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import casadi as ca
import numpy as np

from pmplan.errors import PoseError, SolveError, VerificationError
from pmplan.model.robot import Robot
from pmplan.motion.trajectory import Trajectory, motion_columns
from pmplan.planning import warmstart
from pmplan.planning.backends import ran_by
from pmplan.planning.collocation import lagrange_matrix
from pmplan.planning.limits import LIMITS, DenseSample
from pmplan.planning.objective import needs_deformation
from pmplan.planning.points import det_scale
from pmplan.planning.problem import Problem
from pmplan.planning.progress import ProgressCallback
from pmplan.planning.result import CollocationPolynomial, Result, StartRelaxation, Verification
from pmplan.planning.solver import RawSolution
from pmplan.planning.transcription import CollocationNLP, build

__all__ = [
    "InitialGuess",
    "Result",
    "StartRelaxation",
    "Verification",
    "checked_result",
    "dense_samples",
    "design_robot",
    "solve",
    "verify",
]


def dense_samples(
    nlp: CollocationNLP, raw: RawSolution, refine: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sample the collocation polynomials: t (m,) [s], eta, eta_d, eta_dd (m, 3), and
    the NLP's force polynomial f_nlp (m, 3) [N] at the same times."""
    opt = nlp.problem.transcription
    N, d = opt.intervals, opt.degree
    s = np.arange(refine * d) / (refine * d)
    L = lagrange_matrix(nlp.tau, s)  # (len(s), d+1)
    h = raw.T / N
    f_pts = raw.points["f"]
    ts: list[np.ndarray] = []
    xs: list[np.ndarray] = []
    fs: list[np.ndarray] = []
    for k in range(N):
        xs.append(raw.X[:, k, :] @ L.T)
        fs.append(f_pts[:, nlp.point_index[k]] @ L.T)
        ts.append((k + s) * h)
    ts.append(np.array([raw.T]))
    xs.append(raw.X_end[:, None])
    fs.append(f_pts[:, [nlp.end_index]])
    t = np.concatenate(ts)
    x = np.hstack(xs)
    eta, eta_d, eta_dd = (np.asarray(v).T for v in nlp.to_eta.map(x.shape[1])(x))
    return t, eta, eta_d, eta_dd, np.hstack(fs).T


def _deformation_columns(
    problem: Problem, robot: Robot, eta: np.ndarray, eta_d: np.ndarray, eta_dd: np.ndarray
) -> dict[str, np.ndarray]:
    """deflection1.. [m] and twist1.. [rad] of the compatible deformation of an
    over-constrained ``robot`` (the 2PUR-PSR: links 1 and 2, deflection along u), under
    the problem's compatibility conditions; none for other mechanisms."""
    if not robot.mechanism.over_constrained:
        return {}
    from pmplan.analysis.reactions import deformation

    d = deformation(robot, eta, eta_d, eta_dd, problem.compatibility)
    cols = {}
    for name, values in (("deflection", d.deflection), ("twist", d.twist)):
        for i in range(values.shape[1]):
            cols[f"{name}{i + 1}"] = values[:, i]
    return cols


def verify(
    nlp: CollocationNLP,
    raw: RawSolution,
    robot: Robot | None = None,
    deformation_columns: bool = True,
) -> tuple[Trajectory, Verification]:
    """Re-evaluate the solution with the model of ``robot`` (default: the problem's; with
    [design]: the robot of the optimal parameters, ``design_robot``) on the dense grid;
    deformation_columns: add the links' deflection and twist to the trajectory (not part
    of the verification)."""
    problem = nlp.problem
    robot = robot if robot is not None else design_robot(problem, raw)
    t, eta, eta_d, eta_dd, f_nlp = dense_samples(nlp, raw, problem.verify.refine)
    violations: dict[str, float] = {}
    try:
        robot.check_poses(eta)  # once: the evaluations below skip it
    except PoseError as exc:
        traj = Trajectory(t, eta, eta_d, eta_dd, eta_names=robot.mechanism.eta_names)
        ver = Verification(np.inf, f"reachability: {exc}", np.inf, np.inf, np.inf, False)
        return traj, ver
    f = robot.actuation_forces(eta, eta_d, eta_dd, check=False)
    ik = robot.fn.ik(eta=eta.T)
    q = np.asarray(ik["q"]).T
    margin = np.asarray(ik["reach_margin"]).T
    det_n = np.asarray(ik["det_Jq"]).ravel() / det_scale(robot)
    q_d = robot.actuator_velocities(eta, eta_d, check=False)

    sample = DenseSample(t, eta, eta_d, eta_dd,
                         {"f": f, "q": q, "q_d": q_d, "reach_margin": margin, "det_n": det_n},
                         raw.U)  # fmt: skip
    for limit in LIMITS:
        violations.update(limit.violations(problem, sample))
    worst = max(violations, key=lambda k: violations[k]) if violations else "none"
    max_v = violations.get(worst, 0.0)

    peak = max(float(np.max(np.abs(f))), 1.0)
    fdiff = float(np.max(np.abs(f - f_nlp)))
    x_scale = np.maximum(problem.limits.eta_upper - problem.limits.eta_lower, 1e-9)
    b_err = 0.0
    for k_, bs in ((0, problem.start), (-1, problem.end)):
        for got, want, sc in (
            (eta[k_], bs.eta, x_scale),
            (eta_d[k_], bs.eta_d, x_scale / max(raw.T, 1e-9)),
            (eta_dd[k_], bs.eta_dd, x_scale / max(raw.T, 1e-9) ** 2),
        ):
            b_err = max(b_err, float(np.max(np.abs(got - want) / sc)))
    passed = (
        max_v <= problem.verify.limit_tol
        and fdiff / peak <= problem.verify.force_tol
        and b_err <= 1e-6
    )
    par = np.asarray(ik["parasitic"])
    names = robot.mechanism.parasitic_names
    extra = motion_columns({nm: par[i] for i, nm in enumerate(names)}, q, q_d, f)
    if deformation_columns:
        extra.update(_deformation_columns(problem, robot, eta, eta_d, eta_dd))
    traj = Trajectory(t, eta, eta_d, eta_dd, extra, eta_names=robot.mechanism.eta_names)
    ver = Verification(max_v, worst, fdiff, fdiff / peak, b_err, passed, violations)
    return traj, ver


def design_robot(problem: Problem, raw: RawSolution) -> Robot:
    """The robot of the solution: the problem's, or with [design] the one with the
    solution's design parameters (raw.design [SI])."""
    if problem.design is None:
        return problem.robot
    return problem.design.robot(problem.robot, raw.design)


#: What ``solve`` accepts as a warm start (see pmplan.planning.warmstart).
InitialGuess = Result | warmstart.WarmStart | Trajectory | str | Path | None


def _default_extra(problem: Problem) -> ca.Function | None:
    """The deformation point function when the objective needs one, else None."""
    if not needs_deformation(problem.objective):
        return None
    from pmplan.analysis.reactions import deformation_point_function

    return deformation_point_function(problem.robot, problem.compatibility)


def solve(
    problem: Problem,
    verbose: bool = False,
    raise_on_failure: bool = True,
    extra: ca.Function | None = None,
    initial_guess: InitialGuess = None,
    progress: ProgressCallback | None = None,
) -> Result:
    """Build, solve and verify. Raises SolveError (IPOPT failed) or VerificationError
    (a limit or tolerance exceeded on the dense grid) unless raise_on_failure is False.

    verbose: print the solver's log; progress: called with an IterationInfo after every
    IPOPT iteration (e.g. ``pmplan.planning.progress.ProgressPrinter()``); extra: the
    deformation point function, if the objective needs one (by default taken from
    pmplan.analysis.reactions when it is needed); initial_guess: a previous Result, a
    result directory or trajectory CSV, a Trajectory, or None (then
    problem.initial_guess, or the built guess): see pmplan.planning.warmstart.
    With transcription.continuation, each coarser level is solved first and warm-starts
    the next (a failed level is an error); times and iterations are summed over levels.
    """
    extra = extra if extra is not None else _default_extra(problem)
    ws = _warm_start(problem, initial_guess)
    opt = problem.transcription
    spent = (0.0, 0.0, 0)
    for n in opt.continuation:
        level = dataclasses.replace(opt, intervals=n, continuation=())
        coarse = dataclasses.replace(problem, transcription=level)
        r = _solve_once(coarse, extra, ws, verbose, True, progress)
        spent = (spent[0] + r.build_time, spent[1] + r.solve_time, spent[2] + r.iterations)
        ws = warmstart.from_result(r)
    final = dataclasses.replace(problem, transcription=dataclasses.replace(opt, continuation=()))
    result = _solve_once(final, extra, ws, verbose, raise_on_failure, progress)
    result.build_time += spent[0]
    result.solve_time += spent[1]
    result.iterations += spent[2]
    return result


def _warm_start(problem: Problem, guess: InitialGuess) -> warmstart.WarmStart | None:
    """The WarmStart of ``guess`` (or of problem.initial_guess), checked against problem."""
    key = "initial_guess"
    if guess is None and problem.initial_guess is not None:
        guess, key = problem.initial_guess, f"{problem.source}: initial_guess.result"
    if guess is None:
        return None
    if isinstance(guess, Result):
        ws = warmstart.from_result(guess)
    elif isinstance(guess, Trajectory):
        ws = warmstart.WarmStart(guess, "<trajectory>")
    elif isinstance(guess, warmstart.WarmStart):
        ws = guess
    else:
        ws = warmstart.from_path(guess, key, problem.robot.mechanism.eta_names)
    warmstart.check_compatible(ws, problem, key)
    return ws


def _solve_once(
    problem: Problem,
    extra: ca.Function | None,
    ws: warmstart.WarmStart | None,
    verbose: bool,
    raise_on_failure: bool,
    progress: ProgressCallback | None = None,
) -> Result:
    """One build, solve (from ws if given) and verification."""
    refs = ws.raw.term_refs if ws is not None and ws.raw is not None else None
    nlp = build(problem, extra=extra, term_refs=refs)
    if ws is None:
        raw = nlp.solve(verbose=verbose, progress=progress)
    else:
        x0, lam_x0, lam_g0 = warmstart.start_point(nlp, ws)
        raw = nlp.solve(verbose, x0, lam_x0, lam_g0, progress)
    return checked_result(nlp, raw, raise_on_failure)


def checked_result(
    nlp: CollocationNLP, raw: RawSolution, raise_on_failure: bool, deformation_columns: bool = True
) -> Result:
    """The verified Result of nlp's solution raw (nlp.problem: the problem it solves);
    SolveError / VerificationError if raise_on_failure and it failed; deformation_columns:
    as ``verify``."""
    problem = nlp.problem
    robot = design_robot(problem, raw)
    traj, ver = verify(nlp, raw, robot, deformation_columns)
    keys = problem.design.keys if problem.design is not None else ()
    result = Result(
        name=problem.name,
        success=raw.success and ver.passed,
        status=raw.status,
        objective=raw.objective,
        terms=raw.terms,
        duration=raw.T,
        iterations=raw.iterations,
        build_time=nlp.build_time,
        solve_time=raw.solve_time,
        trajectory=traj,
        verification=ver,
        n_variables=nlp.n_variables,
        n_constraints=nlp.n_constraints,
        robot=robot,
        polynomial=CollocationPolynomial(
            nlp.tau, np.asarray(raw.X), np.asarray(raw.X_end), float(raw.T), nlp.to_eta
        ),  # fmt: skip
        compatibility=problem.compatibility,
        raw=raw,
        robot_file=str(problem.robot.params.source),
        design={k: float(v) for k, v in zip(keys, raw.design, strict=True)},
    )
    if raise_on_failure and not raw.success:
        title, after = ran_by(raw.stats, nlp.backend.name)
        exc = SolveError(
            f"{problem.source}: {title} did not succeed{after}: "
            f"status {raw.status} after "
            f"{raw.iterations} iterations; at its last iterate the largest limit violation "
            f"is {ver.max_limit_violation:.3g} of the limit ({ver.worst_limit}): the problem "
            "may be infeasible (check the limits and the duration)"
        )
        exc.result = result
        raise exc
    if raise_on_failure and not ver.passed:
        exc = VerificationError(
            f"{problem.source}: verification failed: largest limit violation "
            f"{ver.max_limit_violation:.3g} ({ver.worst_limit}, tolerance "
            f"{problem.verify.limit_tol:g}), force difference {ver.force_difference_rel:.3g} "
            f"of peak (tolerance {problem.verify.force_tol:g}), boundary error "
            f"{ver.boundary_error:.3g}"
        )
        exc.result = result
        raise exc
    return result
