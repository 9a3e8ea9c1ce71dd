"""Re-planning one problem from moved boundary states, without rebuilding anything.

    planner = pmplan.Replanner(problem)            # builds the NLP once
    first = planner.solve()                        # the problem as given
    again = planner.solve(end=BoundaryState(eta))  # a moved pose: bounds change only

A ``Replanner`` transcribes its problem once with the duration as variables (the tied
interval lengths H) and keeps one IPOPT instance. Each ``solve`` changes bounds only:
the start and end states, and a fixed duration (equal bounds on H, [s]); it starts
from the previous solution, primal and dual (``pmplan.planning.warmstart``: the chain
is first moved to the new boundary states with the dynamics exact), and verifies the
result on the dense grid like ``pmplan.solve``. For receding-horizon control (re-plan
from the measured state over the remaining time) and interactive pose changes: no
build, no solver set-up, no compile per re-plan.

A measured start can be one no plan can leave within the limits (at the workspace
box's bound, accelerating out of it, faster than the jerk limit can turn). By default
(``relax="on_failure"``) such a re-plan, which IPOPT proves infeasible, is solved again
with the start's velocity and acceleration softened by an exact L1 penalty
(``pmplan.planning.relaxation``; the pose is never moved): the plan starts from the
nearest start from which every limit holds, is verified from there, and is returned
with ``result.relaxation`` saying which components moved and by how much (SI), with
``success`` and ``verification.passed`` False: a relaxed plan is never reported as a
plan from the measured state. A control loop uses it (the robot cannot follow a plan
that does not exist) and logs the relaxation. ``pmplan.solve`` and ``pmplan solve``
never relax: an infeasible problem file is an error there (a user's limits are meant
as given); a single relaxed solve is ``Replanner(problem).solve()``.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import casadi as ca
import numpy as np

from pmplan.errors import ConfigError, SolveError
from pmplan.motion.trajectory import Trajectory
from pmplan.planning import guess as gs
from pmplan.planning import relaxation, warmstart
from pmplan.planning.planner import Result, StartRelaxation, _default_extra, checked_result
from pmplan.planning.problem import BoundaryState, Horizon, Problem
from pmplan.planning.solver import RawSolution, call_ipopt, ipopt_options, ipopt_solver
from pmplan.planning.transcription import CollocationNLP, build

__all__ = ["INFEASIBLE_STATUSES", "RELAX_MODES", "Replanner"]

#: When a Replanner relaxes the start state (``pmplan.planning.relaxation``): never;
#: on_failure, after the unrelaxed solve ended in INFEASIBLE_STATUSES (the default: a
#: feasible re-plan costs nothing more); always (one solve of the relaxed NLP: the
#: exact penalty gives the same optimum when the re-plan is feasible)
RELAX_MODES = ("never", "on_failure", "always")
#: IPOPT's statuses of a re-plan that cannot meet its constraints (other failures, e.g.
#: the iteration limit, are not the start's to fix: no relaxation is tried)
INFEASIBLE_STATUSES = ("Infeasible_Problem_Detected", "Restoration_Failed")
#: a start component counts as moved when it moved by more than this, in the NLP's
#: scaling (half the box over T_ref, T_ref^2): IPOPT's tol is 1e-6
ZERO_RELAXATION = 1e-6


class Replanner:
    """One problem, re-solved from moved boundary states (module docstring).

    problem: a fixed-duration or free-duration problem without a path (IPOPT); extra:
    the deformation point function (default: as ``pmplan.solve``); deformation_columns:
    whether the Results' trajectories carry the links' deflection and twist (off by
    default: a quarter to a half of a short re-plan's verification time; the limits and
    forces are verified either way); relax: when to relax an infeasible start state
    (``RELAX_MODES``; the pose is never moved, its velocity and acceleration are, at
    the exact L1 penalty ``penalty``: ``pmplan.planning.relaxation``). build_time [s]:
    the one build; ``last``: the latest successful (or relaxed and verified) Result
    (the next solve starts from it).
    """

    def __init__(
        self,
        problem: Problem,
        extra: ca.Function | None = None,
        deformation_columns: bool = False,
        relax: str = "on_failure",
        penalty: float = relaxation.DEFAULT_PENALTY,
    ) -> None:
        self.deformation_columns = deformation_columns
        if relax not in RELAX_MODES:
            raise ConfigError(problem.source, "relax", relax, f"one of {', '.join(RELAX_MODES)}")
        if not penalty > 0.0:
            raise ConfigError(problem.source, "penalty", penalty, "a positive L1 weight")
        self.relax, self.penalty = relax, float(penalty)
        self._relaxed_nlp: relaxation.RelaxedNLP | None = None
        self._relaxed_solvers: dict[bool, ca.Function] = {}
        if problem.path is not None:
            raise ConfigError(problem.source, "path", "given",
                              "re-planning moves boundary states; a path has none")  # fmt: skip
        if problem.transcription.solver not in ("ipopt", "auto"):
            raise ConfigError(problem.source, "transcription.solver",
                              problem.transcription.solver, "the Replanner runs IPOPT")  # fmt: skip
        self.problem = problem
        self._fixed = not problem.horizon.free
        T = float(problem.horizon.duration or 0.0) if self._fixed else problem.horizon.guess
        base = problem
        if self._fixed:  # the duration as bounds on H: free within [lower, T] when built
            base = dataclasses.replace(
                problem, horizon=Horizon(duration=None, lower=min(0.01, T / 2), upper=T, guess=T)
            )
        t0 = time.perf_counter()
        extra = extra if extra is not None else _default_extra(problem)
        self.nlp: CollocationNLP = build(base, extra=extra)
        self._lbg, self._ubg = self.nlp.lbg.copy(), self.nlp.ubg.copy()
        if self._fixed and "tied_lengths" in self.nlp.constraints:
            # H is fixed by its bounds: its ties would be rows without variables (IPOPT
            # would see a rank-deficient Jacobian); unbounded, they constrain nothing
            tied = self.nlp.constraints["tied_lengths"].slice
            self._lbg[tied], self._ubg[tied] = -np.inf, np.inf
        self._solvers: dict[bool, ca.Function] = {}
        self.build_time = time.perf_counter() - t0
        self.last: Result | None = None

    def _instance(
        self,
        cache: dict[bool, ca.Function],
        nlp: dict[str, ca.MX],
        derivatives: dict[str, ca.Function],
        warm: bool,
    ) -> ca.Function:
        """cache[warm]: the IPOPT instance of nlp (cold or warm-start options), created on
        first use."""
        if warm not in cache:
            opts = ipopt_options(self.nlp.ipopt_options, derivatives, False, warm,
                                 free_duration=not self._fixed)  # fmt: skip
            cache[warm] = ipopt_solver(nlp, opts)
        return cache[warm]

    def _solver(self, warm: bool) -> ca.Function:
        """The IPOPT instance (cold or warm-start options), created on first use."""
        return self._instance(self._solvers, self.nlp.nlp, self.nlp.derivatives, warm)

    def problem_for(
        self,
        start: BoundaryState | None = None,
        end: BoundaryState | None = None,
        duration: float | None = None,
    ) -> Problem:
        """The problem with the start / end state and the duration [s] replaced (None:
        as given); validated like any Problem (a bad pose is a ConfigError)."""
        changes: dict[str, Any] = {}
        if start is not None:
            changes["start"] = start
        if end is not None:
            changes["end"] = end
        if duration is not None:
            if not self._fixed:
                raise ConfigError(self.problem.source, "horizon.duration", duration,
                                  "the problem's duration is free: it cannot be set")  # fmt: skip
            T0 = float(self.problem.horizon.duration or 0.0)
            if not 0.0 < duration <= T0:
                raise ConfigError(self.problem.source, "horizon.duration", duration,
                                  f"a re-plan's duration lies in (0, {T0:g}] s")  # fmt: skip
            changes["horizon"] = Horizon(duration=float(duration))
        return dataclasses.replace(self.problem, **changes) if changes else self.problem

    def solve(
        self,
        start: BoundaryState | None = None,
        end: BoundaryState | None = None,
        duration: float | None = None,
        initial_guess: Trajectory | Result | None = None,
        raise_on_failure: bool = True,
    ) -> Result:
        """Solve with the boundary states / duration [s] replaced (None: as given),
        starting from initial_guess (a Trajectory over the new duration, e.g. the last
        plan shifted in time, or a Result) or else the last solution (or, the first time,
        the built guess). Raises SolveError / VerificationError like ``pmplan.solve``
        unless raise_on_failure is False; a failed solve does not replace ``last``.
        A relaxed re-plan (``relax``; ``result.relaxation``) is returned, not raised,
        when it verifies from its relaxed start, and becomes ``last``."""
        problem = self.problem_for(start, end, duration)
        nlp = self._nlp_for(problem)
        prev = self.last
        if initial_guess is None and prev is not None:
            initial_guess = prev
        if isinstance(initial_guess, Result):
            ws = warmstart.from_result(initial_guess)
        elif isinstance(initial_guess, Trajectory):
            raw = prev.raw if prev is not None else None
            ws = warmstart.WarmStart(initial_guess, "<trajectory>", None, raw)
        else:
            ws = None
        if ws is None:  # the built guess, moved to the new boundary states
            x0, lam_x0, lam_g0 = nlp.x0.copy(), None, None
            warmstart.move_to_boundaries(nlp, x0)
        else:
            x0, lam_x0, lam_g0 = warmstart.start_point(nlp, ws)
        if self.relax == "always":
            result = self._solve_relaxed(nlp, x0, lam_x0, lam_g0, raise_on_failure)
        else:
            warm = lam_x0 is not None and lam_g0 is not None
            out = call_ipopt(self._solver(warm), nlp.bounds, np.clip(x0, nlp.lbx, nlp.ubx),
                             lam_x0, lam_g0)  # fmt: skip
            raw = nlp.raw_solution(out.x, out.stats, out.f, out.elapsed, out.lam_x, out.lam_g)
            if raw.status in INFEASIBLE_STATUSES and self.relax == "on_failure":
                # cold multipliers: the failed solve's point is no guide to the relaxed one
                result = self._solve_relaxed(nlp, x0, None, None, raise_on_failure, raw)
            else:
                result = checked_result(nlp, raw, raise_on_failure, self.deformation_columns)
        result.build_time = 0.0
        if result.success or (result.relaxation is not None and result.relaxation.verified):
            self.last = result
        return result

    def _relaxed(self) -> relaxation.RelaxedNLP:
        """The relaxed NLP (``pmplan.planning.relaxation``), built on first use."""
        if self._relaxed_nlp is None:
            self._relaxed_nlp = relaxation.relaxed_nlp(self.nlp, self.penalty)
        return self._relaxed_nlp

    def _relaxed_solver(self, warm: bool) -> ca.Function:
        """The relaxed NLP's IPOPT instance (cold or warm options), created on first use."""
        rel = self._relaxed()
        return self._instance(self._relaxed_solvers, rel.nlp, rel.derivatives, warm)

    def _solve_relaxed(
        self,
        nlp: CollocationNLP,
        x0: np.ndarray,
        lam_x0: np.ndarray | None,
        lam_g0: np.ndarray | None,
        raise_on_failure: bool,
        first: RawSolution | None = None,
    ) -> Result:
        """Solve the relaxed NLP (from x0 and, if both given, the base multipliers) and
        verify: from the given start when the start was not moved (a Result like any),
        else from the relaxed start, with ``relaxation`` telling how (module
        ``pmplan.planning.relaxation``). first: the failed unrelaxed solve, if one ran
        (its time and iterations are added)."""
        rel = self._relaxed()
        z0, lx, lg = rel.start_point(np.clip(x0, nlp.lbx, nlp.ubx), lam_x0, lam_g0)
        bounds = rel.bounds(nlp)
        warm = lx is not None and lg is not None
        out = call_ipopt(self._relaxed_solver(warm), bounds,
                         np.clip(z0, bounds["lbx"], bounds["ubx"]), lx, lg)  # fmt: skip
        w, lam_x, lam_g, s = rel.split(out.x, out.lam_x, out.lam_g)
        scaled = s[: rel.k] - s[rel.k :]
        f = out.f - rel.penalty * float(np.sum(s))  # the plan's own objective
        elapsed = out.elapsed + (first.solve_time if first is not None else 0.0)
        stats = dict(out.stats)
        if first is not None:
            stats["iter_count"] = int(stats.get("iter_count", 0)) + max(first.iterations, 0)
        raw = nlp.raw_solution(w, stats, f, elapsed, lam_x, lam_g)
        moved = np.abs(scaled) > ZERO_RELAXATION
        if not moved.any():
            return checked_result(nlp, raw, raise_on_failure, self.deformation_columns)
        given = nlp.problem.start
        n = given.eta.size
        x_plan = raw.X[:, 0, 0]
        planned = BoundaryState(given.eta, x_plan[n : 2 * n], x_plan[2 * n : 3 * n])
        relaxed = dataclasses.replace(nlp, problem=dataclasses.replace(nlp.problem,
                                                                       start=planned))  # fmt: skip
        result = checked_result(relaxed, raw, False, self.deformation_columns)
        names, units = _start_components(nlp.problem)
        delta = np.concatenate([planned.eta_d - given.eta_d, planned.eta_dd - given.eta_dd])
        changes = {names[i]: float(delta[i]) for i in np.flatnonzero(moved)}
        ver = result.verification
        result.relaxation = StartRelaxation(
            given=given, planned=planned, changes=changes,
            units={k: units[k] for k in changes}, scaled_l1=float(np.sum(np.abs(scaled))),
            penalty=rel.penalty, verified=raw.success and ver.passed,
            first_status=first.status if first is not None else "",
        )  # fmt: skip
        result.verification = dataclasses.replace(ver, passed=False, start_relaxation=changes)
        result.success = False
        if raise_on_failure and not result.relaxation.verified:
            exc = SolveError(
                f"{nlp.problem.source}: the re-plan is infeasible from its start state and "
                f"its relaxation ({result.relaxation.describe()}) did not verify: status "
                f"{raw.status}, largest limit violation {ver.max_limit_violation:.3g} "
                f"({ver.worst_limit})"
            )
            exc.result = result
            raise exc
        return result

    def _nlp_for(self, problem: Problem) -> CollocationNLP:
        """The built NLP seen as one of ``problem``: its bounds (boundary states, the
        duration on H) and its problem (for the guesses and the verification)."""
        base = self.nlp
        lay, sc = base.layout, base.scales
        lbx, ubx = gs.fill_bounds(lay, problem, sc)
        if self._fixed:
            lay.put(lbx, "H", float(problem.horizon.duration or 0.0) / sc.T_ref)
            lay.put(ubx, "H", float(problem.horizon.duration or 0.0) / sc.T_ref)
        else:
            lay.put(lbx, "H", lay.get(base.lbx, "H"))
            lay.put(ubx, "H", lay.get(base.ubx, "H"))
        return dataclasses.replace(base, problem=problem, lbx=lbx, ubx=ubx, lbg=self._lbg,
                                   ubg=self._ubg)  # fmt: skip


def _start_components(problem: Problem) -> tuple[list[str], dict[str, str]]:
    """The softened start components' names (eta_d's, then eta_dd's: "z_d", ...,
    "phi_dd") and their units ("m/s", "rad/s^2", ...)."""
    coords = problem.robot.mechanism.eta
    names = [c.name + "_d" for c in coords] + [c.name + "_dd" for c in coords]
    units = [c.unit + "/s" for c in coords] + [c.unit + "/s^2" for c in coords]
    return names, dict(zip(names, units, strict=True))
