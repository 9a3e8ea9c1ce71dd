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
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import casadi as ca
import numpy as np

from pmplan.errors import ConfigError
from pmplan.motion.trajectory import Trajectory
from pmplan.planning import guess as gs
from pmplan.planning import warmstart
from pmplan.planning.planner import Result, _default_extra, checked_result
from pmplan.planning.problem import BoundaryState, Horizon, Problem
from pmplan.planning.solver import call_ipopt, ipopt_options, ipopt_solver
from pmplan.planning.transcription import CollocationNLP, build

__all__ = ["Replanner"]


class Replanner:
    """One problem, re-solved from moved boundary states (module docstring).

    problem: a fixed-duration or free-duration problem without a path (IPOPT); extra:
    the deformation point function (default: as ``pmplan.solve``); deformation_columns:
    whether the Results' trajectories carry the links' deflection and twist (off by
    default: a quarter to a half of a short re-plan's verification time; the limits and
    forces are verified either way). build_time [s]: the one build; ``last``: the latest
    successful Result (the next solve starts from it).
    """

    def __init__(
        self,
        problem: Problem,
        extra: ca.Function | None = None,
        deformation_columns: bool = False,
    ) -> None:
        self.deformation_columns = deformation_columns
        if problem.path is not None:
            raise ConfigError(problem.source, "path", "given",
                              "re-planning moves boundary states; a path has none")  # fmt: skip
        if problem.transcription.solver != "ipopt":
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

    def _solver(self, warm: bool) -> ca.Function:
        """The IPOPT instance (cold or warm-start options), created on first use."""
        if warm not in self._solvers:
            opts = ipopt_options(self.nlp.ipopt_options, self.nlp.derivatives, False, warm,
                                 free_duration=not self._fixed)  # fmt: skip
            self._solvers[warm] = ipopt_solver(self.nlp.nlp, opts)
        return self._solvers[warm]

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
        unless raise_on_failure is False; a failed solve does not replace ``last``."""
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
        warm = lam_x0 is not None and lam_g0 is not None
        bounds = dict(lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
        out = call_ipopt(self._solver(warm), bounds, np.clip(x0, nlp.lbx, nlp.ubx),
                         lam_x0, lam_g0)  # fmt: skip
        raw = nlp.raw_solution(out.x, out.stats, out.f, out.elapsed, out.lam_x, out.lam_g)
        result = checked_result(nlp, raw, raise_on_failure, self.deformation_columns)
        result.build_time = 0.0
        if result.success:
            self.last = result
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
