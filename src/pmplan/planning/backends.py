"""The NLP solvers as backend objects, and the registry ``[transcription] solver`` picks from.

A ``SolverBackend`` owns what is particular to one solver: its options (pmplan's
defaults, the effective set, their check against the solver itself), what the
transcription must build for it (``stage_structured``: the epigraph variables as
per-stage copies and the stage order of ``pmplan.planning.stages``;
``compiled_derivatives``: the compiled per-point derivatives as nlpsol's jac_g and
hess_lag, or CasADi's AD throughout), the problems it refuses, the run itself and its
provenance record (summary.json's "solver": its name and effective options).
Adding a backend: subclass ``SolverBackend`` and ``register_backend`` it.

The default, "auto" (``AutoBackend``), picks the fastest backend that takes the problem
and falls back to IPOPT where that one does not converge.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from pmplan.planning.solver_options import (
    FATROP_DEFAULTS,
    check_solver_options,
    effective_ipopt_options,
)

if TYPE_CHECKING:
    from pmplan.planning.problem import Problem
    from pmplan.planning.progress import ProgressCallback
    from pmplan.planning.solver import SolverOutput
    from pmplan.planning.transcription import CollocationNLP

__all__ = [
    "BACKENDS",
    "AutoBackend",
    "CondensedSqpBackend",
    "FatropBackend",
    "IpoptBackend",
    "SolverBackend",
    "SqpBackend",
    "backend_names",
    "get_backend",
    "ran_by",
    "register_backend",
]


class SolverBackend:
    """One NLP solver. ``name``: its [transcription] solver value; ``title``: its name in
    messages; ``stage_structured``, ``compiled_derivatives``: the NLP form it takes
    (module docstring). The user's options are the problem's [ipopt] table
    (``TranscriptionOptions.ipopt``)."""

    name: ClassVar[str] = ""
    title: ClassVar[str] = ""
    stage_structured: ClassVar[bool] = False
    compiled_derivatives: ClassVar[bool] = True

    def effective_options(self, user: dict[str, Any], verbose: bool = False) -> dict[str, Any]:
        """The options a solve uses: pmplan's defaults, then the user's."""
        raise NotImplementedError

    def check_options(self, options: dict[str, Any]) -> None:
        """SolverOptionError for the first option the solver refuses (asking the solver)."""
        check_solver_options(self.name, options)

    def refusal(self, problem: Problem) -> str | None:
        """Why this solver cannot take ``problem`` (a message ending in what to use
        instead), or None: it takes it."""
        return None

    def check_problem(self, c: Any, problem: Problem) -> None:
        """ConfigError (through c.fail) naming transcription.solver for a problem this
        solver cannot take (``refusal``)."""
        why = self.refusal(problem)
        if why is not None:
            c.fail("transcription.solver", self.name, why)

    def after_build(self, nlp: CollocationNLP) -> None:
        """ConfigError if the built NLP does not have the form the solver needs."""

    def solve(
        self,
        nlp: CollocationNLP,
        verbose: bool,
        x0: np.ndarray,
        lam_x0: np.ndarray | None,
        lam_g0: np.ndarray | None,
        progress: ProgressCallback | None,
    ) -> SolverOutput:
        """One run on the built (scaled) NLP from x0 (n_variables,), warm with the
        multipliers lam_x0 (n_variables,), lam_g0 (n_constraints,) when both are given."""
        raise NotImplementedError

    def record(
        self, user: dict[str, Any], verbose: bool = False, ran: str | None = None
    ) -> dict[str, Any]:
        """summary.json's solver: the name and the effective options of a cold solve
        (ran: the backend that ran it, when this one delegates: ``AutoBackend``)."""
        return {"name": self.name, "options": self.effective_options(user, verbose)}

    def chosen(self, problem: Problem) -> SolverBackend:
        """The backend that runs ``problem`` (itself; ``AutoBackend``: the one it picks)."""
        return self


class IpoptBackend(SolverBackend):
    """IPOPT (interior point, MUMPS) with the compiled derivatives (jac_g, hess_lag) and,
    warm, the settings of ``pmplan.planning.solver.ipopt_options``."""

    name = "ipopt"
    title = "IPOPT"

    def effective_options(self, user: dict[str, Any], verbose: bool = False) -> dict[str, Any]:
        return effective_ipopt_options(user, verbose)

    def solve(
        self,
        nlp: CollocationNLP,
        verbose: bool,
        x0: np.ndarray,
        lam_x0: np.ndarray | None,
        lam_g0: np.ndarray | None,
        progress: ProgressCallback | None,
    ) -> SolverOutput:
        from pmplan.planning.progress import iteration_callback_options
        from pmplan.planning.solver import ipopt_options, run_ipopt

        warm = lam_x0 is not None and lam_g0 is not None
        opts = ipopt_options(nlp.ipopt_options, nlp.derivatives, verbose, warm,
                             nlp.problem.horizon.free)  # fmt: skip
        if progress is not None:
            opts.update(iteration_callback_options(progress, nlp.nlp, nlp.lbx, nlp.ubx,
                                                   nlp.lbg, nlp.ubg))  # fmt: skip
        return run_ipopt(nlp.nlp, opts, nlp.bounds, x0, lam_x0, lam_g0)


class FatropBackend(SolverBackend):
    """fatrop (structure-exploiting interior point) on the NLP in stage order, its
    derivatives by CasADi's AD; fixed-duration problems without peak terms, no [design]."""

    name = "fatrop"
    title = "fatrop"
    stage_structured = True
    compiled_derivatives = False

    def effective_options(self, user: dict[str, Any], verbose: bool = False) -> dict[str, Any]:
        return {**FATROP_DEFAULTS, **user}

    def refusal(self, problem: Problem) -> str | None:
        return "[design] couples every stage: use ipopt" if problem.design is not None else None

    def after_build(self, nlp: CollocationNLP) -> None:
        from pmplan.planning.stages import check_stages

        check_stages(nlp)

    def solve(
        self,
        nlp: CollocationNLP,
        verbose: bool,
        x0: np.ndarray,
        lam_x0: np.ndarray | None,
        lam_g0: np.ndarray | None,
        progress: ProgressCallback | None,
    ) -> SolverOutput:
        from pmplan.planning.fatrop import run_fatrop
        from pmplan.planning.stages import stage_order

        return run_fatrop(nlp.nlp, stage_order(nlp), nlp.ipopt_options, verbose, nlp.bounds, x0,
                          lam_x0, lam_g0)  # fmt: skip


class SqpBackend(SolverBackend):
    """CasADi's sqpmethod (SQP, a line search on the l1 merit function) with the
    compiled derivatives IPOPT gets (jac_g; the exact Hessian of the Lagrangian made
    positive definite block by block, ``pmplan.planning.sqp.BlockReflect``), its QPs by
    qrqp; the problem's options table holds sqpmethod's options
    (``pmplan.planning.sqp.SQP_DEFAULTS``). [design] is refused (its parameters couple
    every block).

    Why these and not others (measured side by side, benchmarks/bench_planner.py
    --backends ipopt,sqp; tests/test_sqp.py; docs/performance.md, "SQP"): sqpmethod's
    own "regularize" (a Gershgorin shift) does not converge on paper_min_force at 5
    intervals in 200 iterations, the block-reflected Hessian in 6. qrqp is the QP solver
    that solved these QPs in trials (osqp and highs did not, hpipm needs a stage-wise QP
    that sqpmethod does not give it, the dense ones are too large), and its QPs grow
    steeply with the size: at 50 intervals 14 ms to 2.6 s each. So SQP is slower than
    IPOPT on every shipped problem (6-36x where it converges at 50 intervals) and not
    reliable at their sizes: a run that does not converge is a SolveError with
    sqpmethod's status, never a result, and "auto" never picks it.
    """

    name = "sqp"
    title = "SQP (sqpmethod)"

    def refusal(self, problem: Problem) -> str | None:
        opts = getattr(problem.transcription, "ipopt", {})
        block = not isinstance(opts, dict) or opts.get("convexify", "block-reflect") != "sqpmethod"
        if problem.design is not None and block:
            return ("[design] couples every point's Hessian block (block-reflect would "
                    "decompose one dense matrix): use ipopt")  # fmt: skip
        return None

    def effective_options(self, user: dict[str, Any], verbose: bool = False) -> dict[str, Any]:
        from pmplan.planning.sqp import effective_sqp_options

        return effective_sqp_options(user, verbose)

    def solve(
        self,
        nlp: CollocationNLP,
        verbose: bool,
        x0: np.ndarray,
        lam_x0: np.ndarray | None,
        lam_g0: np.ndarray | None,
        progress: ProgressCallback | None,
    ) -> SolverOutput:
        from pmplan.planning.sqp import run_sqp

        return run_sqp(nlp.nlp, nlp.derivatives, nlp.ipopt_options, verbose, nlp.bounds, x0,
                       lam_x0, lam_g0, progress)  # fmt: skip


class CondensedSqpBackend(SolverBackend):
    """An SQP in the jerks alone on dense QPs (``pmplan.planning.condensed``): for a
    fixed duration the states are affine in the jerks, the NLP's own f, g and compiled
    derivatives are composed with that map, the condensed Hessian of the Lagrangian is
    made positive definite, the QPs are solved by daqp. Refused (they are not affine in
    the jerks or not smooth): a free duration, a [path], [design], lifted = true, and
    objective terms other than CONDENSED_TERMS (the peak terms' epigraphs did not
    converge in trials). The options table holds the SQP's options
    (``pmplan.planning.condensed.CONDENSED_DEFAULTS``)."""

    name = "condensed"
    title = "condensed SQP (daqp)"
    #: The objective terms it takes (smooth sums of squares in the jerks' map; with
    #: deformation_l2 it gives IPOPT's optimum of paper_min_deformation, tests/test_condensed.py).
    CONDENSED_TERMS: ClassVar[tuple[str, ...]] = ("force_l2", "jerk_l2", "deformation_l2")

    def refusal(self, problem: Problem) -> str | None:
        if problem.horizon.free:
            return "a free duration makes the states nonlinear in the jerks: use ipopt"
        if problem.path is not None:
            return "a [path] makes the poses nonlinear in the chain: use ipopt"
        if problem.design is not None:
            return "[design] is not in the condensed map: use ipopt"
        if problem.transcription.lifted:
            return "lifted = true is not in the condensed map: use lifted = false"
        other = [k for k in problem.objective if k not in self.CONDENSED_TERMS]
        if other:
            return (f"objective term(s) {', '.join(other)} not supported (only "
                    f"{', '.join(self.CONDENSED_TERMS)}): use ipopt")  # fmt: skip
        return None

    def check_options(self, options: dict[str, Any]) -> None:
        from pmplan.planning.condensed import check_condensed_options

        check_condensed_options(options)

    def after_build(self, nlp: CollocationNLP) -> None:
        from pmplan.planning.condensed import cached_map

        cached_map(nlp)

    def effective_options(self, user: dict[str, Any], verbose: bool = False) -> dict[str, Any]:
        from pmplan.planning.condensed import effective_condensed_options

        return effective_condensed_options(user, verbose)

    def solve(
        self,
        nlp: CollocationNLP,
        verbose: bool,
        x0: np.ndarray,
        lam_x0: np.ndarray | None,
        lam_g0: np.ndarray | None,
        progress: ProgressCallback | None,
    ) -> SolverOutput:
        from pmplan.planning.condensed import run_condensed

        return run_condensed(nlp, nlp.ipopt_options, verbose, x0, lam_x0, lam_g0, progress)


class AutoBackend(SolverBackend):
    """The default: the fastest backend that takes the problem, IPOPT where it does not
    converge. That is the condensed SQP (``CondensedSqpBackend``) for the problems it
    takes (fixed duration, force_l2 / jerk_l2 / deformation_l2 objectives, no [path] or
    [design]) when the options table holds nothing but the options both solvers share
    (AUTO_SHARED), and IPOPT for everything else; a condensed run that does not converge
    is run again by IPOPT from the same start (its time added, the condensed status kept
    as ``stats["fallback"]``). ``stats["backend"]`` names the backend whose run is the
    result. The options table is IPOPT's (checked as such).

    Why (benchmarks/bench_planner.py --sections solve,warm --backends ipopt,auto;
    docs/performance.md, "The default solver"): on the problems it takes, at 50 x 3, the
    condensed SQP solves in 0.25-0.79 of IPOPT's time cold and is faster warm on all but
    prs_min_force, at the same verified optimum (tests/test_condensed.py); IPOPT is the
    fastest that converges on the others (sqpmethod is 6-58x slower, fatrop's AD Hessian
    50 ms an iteration)."""

    name = "auto"
    title = "auto (condensed SQP, else IPOPT)"
    #: Options the condensed SQP takes with IPOPT's meaning (tolerance, iterations).
    AUTO_SHARED: ClassVar[tuple[str, ...]] = ("tol", "max_iter")

    def chosen(self, problem: Problem) -> SolverBackend:
        cond = BACKENDS["condensed"]
        user = getattr(problem.transcription, "ipopt", {})
        if not isinstance(user, dict) or any(k not in self.AUTO_SHARED for k in user):
            return BACKENDS["ipopt"]
        return cond if cond.refusal(problem) is None else BACKENDS["ipopt"]

    def effective_options(self, user: dict[str, Any], verbose: bool = False) -> dict[str, Any]:
        return effective_ipopt_options(user, verbose)

    def check_options(self, options: dict[str, Any]) -> None:
        check_solver_options("ipopt", options)

    def after_build(self, nlp: CollocationNLP) -> None:
        self.chosen(nlp.problem).after_build(nlp)

    def record(
        self, user: dict[str, Any], verbose: bool = False, ran: str | None = None
    ) -> dict[str, Any]:
        runner = BACKENDS.get(ran or "ipopt", BACKENDS["ipopt"])
        return {"name": self.name, "ran": runner.name,
                "options": runner.effective_options(user, verbose)}  # fmt: skip

    def solve(
        self,
        nlp: CollocationNLP,
        verbose: bool,
        x0: np.ndarray,
        lam_x0: np.ndarray | None,
        lam_g0: np.ndarray | None,
        progress: ProgressCallback | None,
    ) -> SolverOutput:
        first = self.chosen(nlp.problem)
        out = first.solve(nlp, verbose, x0, lam_x0, lam_g0, progress)
        stats = {**out.stats, "backend": first.name}
        if first.name != "ipopt" and not out.stats.get("success", False):
            ipopt = BACKENDS["ipopt"]
            again = ipopt.solve(nlp, verbose, x0, lam_x0, lam_g0, progress)
            why = f"{first.name}: {out.stats.get('return_status', 'failed')}"
            stats = {**again.stats, "backend": ipopt.name, "fallback": why}
            return dataclasses.replace(again, stats=stats, elapsed=out.elapsed + again.elapsed)
        return dataclasses.replace(out, stats=stats)


def ran_by(stats: dict[str, Any], requested: str) -> tuple[str, str]:
    """(the title of the backend whose run ``stats`` are: "backend", else ``requested``;
    auto's fallback as " (after condensed: QP_Failed)", else "")."""
    title = get_backend(str(stats.get("backend", requested))).title
    return title, f" (after {stats['fallback']})" if "fallback" in stats else ""


#: The solvers by their [transcription] solver name.
BACKENDS: dict[str, SolverBackend] = {
    b.name: b
    for b in (AutoBackend(), IpoptBackend(), FatropBackend(), SqpBackend(), CondensedSqpBackend())
}


def register_backend(backend: SolverBackend) -> SolverBackend:
    """Add ``backend`` to BACKENDS under its name (one of the same name is replaced)."""
    if not backend.name:
        raise ValueError(f"solver backend {type(backend).__name__}: needs a name")
    BACKENDS[backend.name] = backend
    return backend


def backend_names() -> str:
    """The registered names for messages: '"ipopt" or "fatrop"'."""
    names = [f'"{n}"' for n in BACKENDS]
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]


def get_backend(name: str) -> SolverBackend:
    """The backend registered as ``name`` (KeyError naming the known ones otherwise)."""
    try:
        return BACKENDS[name]
    except KeyError:
        raise KeyError(f"unknown solver {name!r} (known: {backend_names()})") from None
