"""The solver call: IPOPT's options (one place), its nlpsol runs, the raw solution and
the SolverOutput every backend returns (fatrop's run: ``pmplan.planning.fatrop``).

The derivatives IPOPT is given come from ``pmplan.planning.derivatives``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from pmplan.planning.solver_options import IPOPT_DEFAULTS as IPOPT_DEFAULTS
from pmplan.planning.solver_options import effective_ipopt_options


@dataclass
class RawSolution:
    """What the solver returned, unscaled. X: (n_x, N, d+1) states; X_end (n_x,);
    U: (n_u, N) jerks; T [s]; points: the model's outputs at the NLP's points;
    w, lam_x (n_variables,), lam_g (n_constraints,): the scaled primal and dual
    solution, signature: the NLP's layout, term_refs: its objective's normalization
    (for warm starts); design (k,): the design parameters [SI] ([design]; else empty)."""

    success: bool
    status: str
    iterations: int
    objective: float
    T: float
    X: np.ndarray
    X_end: np.ndarray
    U: np.ndarray
    points: dict[str, np.ndarray]
    terms: dict[str, float]
    solve_time: float
    stats: dict[str, Any] = field(default_factory=dict)
    w: np.ndarray = field(default_factory=lambda: np.zeros(0))
    lam_x: np.ndarray = field(default_factory=lambda: np.zeros(0))
    lam_g: np.ndarray = field(default_factory=lambda: np.zeros(0))
    signature: tuple[Any, ...] = ()
    term_refs: dict[str, float] = field(default_factory=dict)
    design: np.ndarray = field(default_factory=lambda: np.zeros(0))


def ipopt_options(
    user: dict[str, Any],
    derivatives: dict[str, ca.Function],
    verbose: bool,
    warm: bool,
    free_duration: bool = False,
) -> dict[str, Any]:
    """nlpsol's options: pmplan's IPOPT defaults and the user's
    (``solver_options.effective_ipopt_options``: the one place of the defaults), the
    warm-start settings when warm (start from given multipliers too, unless the user set
    them), then the derivatives. Warm with a fixed duration: the monotone barrier from
    mu = 1e-7 (the active set barely moves: 3 re-plan iterations, against 4 adaptive; a
    pose change of paper_min_peak_force 5 against 16); with a free one the adaptive
    barrier from 1e-6 (a min-time optimum's switching structure moves with the pose:
    the monotone barrier from 1e-7 took 213 iterations against 84)."""
    opts: dict[str, Any] = {"print_time": False, "calc_lam_p": False}
    warm_opts: dict[str, Any] = {}
    if warm:
        warm_opts = dict(warm_start_init_point="yes", warm_start_bound_push=1e-9,
                         warm_start_mult_bound_push=1e-9, mu_init=1e-6)  # fmt: skip
        if not free_duration:
            warm_opts.update(mu_strategy="monotone", mu_init=1e-7)
    base = effective_ipopt_options({**warm_opts, **user}, verbose)
    opts.update({f"ipopt.{k}": v for k, v in base.items()})
    opts.update(derivatives)
    return opts


@dataclass(frozen=True)
class SolverOutput:
    """One nlpsol run: x (n,), lam_x (n,), lam_g (m,), f, stats (CasADi's, and
    t_proc_solve: the call's CPU time [s]), wall time [s]."""

    x: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    f: float
    stats: dict[str, Any]
    elapsed: float

    @classmethod
    def of(cls, sol: dict[str, Any], stats: dict[str, Any], elapsed: float) -> SolverOutput:
        """The output of an nlpsol call's result ``sol`` (x, lam_x, lam_g, f)."""
        x, lx, lg = (np.asarray(sol[k]).ravel() for k in ("x", "lam_x", "lam_g"))
        return cls(x, lx, lg, float(sol["f"]), stats, elapsed)

    @classmethod
    def raised(cls, x0: np.ndarray, n_g: int, status: str, t0: float) -> SolverOutput:
        """A solver that raised instead of returning a status (started at perf_counter
        ``t0``): not successful, x = x0, zero multipliers (n_g constraints), f = nan."""
        stats = {"success": False, "return_status": status, "iter_count": -1}
        return cls(x0.copy(), np.zeros_like(x0), np.zeros(n_g), np.nan, stats,
                   time.perf_counter() - t0)  # fmt: skip


def ipopt_solver(nlp: dict[str, ca.MX], opts: dict[str, Any]) -> ca.Function:
    """The IPOPT instance of ``nlp`` with nlpsol options ``opts`` (``ipopt_options``)."""
    return ca.nlpsol("pmplan_ocp", "ipopt", nlp, opts)


def call_ipopt(
    solver: ca.Function,
    bounds: dict[str, np.ndarray],
    x0: np.ndarray,
    lam_x0: np.ndarray | None = None,
    lam_g0: np.ndarray | None = None,
) -> SolverOutput:
    """Run an IPOPT instance once from x0 (and the multipliers, if both given);
    bounds: lbx, ubx, lbg, ubg."""
    args: dict[str, Any] = dict(x0=x0, **bounds)
    if lam_x0 is not None and lam_g0 is not None:
        args.update(lam_x0=lam_x0, lam_g0=lam_g0)
    t0, c0 = time.perf_counter(), time.process_time()
    sol = solver(**args)
    elapsed = time.perf_counter() - t0
    stats = dict(solver.stats())
    stats["t_proc_solve"] = time.process_time() - c0  # CPU time of the whole solver call
    return SolverOutput.of(sol, stats, elapsed)


def run_ipopt(
    nlp: dict[str, ca.MX],
    opts: dict[str, Any],
    bounds: dict[str, np.ndarray],
    x0: np.ndarray,
    lam_x0: np.ndarray | None = None,
    lam_g0: np.ndarray | None = None,
) -> SolverOutput:
    """Create the IPOPT solver and run it once; bounds: lbx, ubx, lbg, ubg."""
    return call_ipopt(ipopt_solver(nlp, opts), bounds, x0, lam_x0, lam_g0)
