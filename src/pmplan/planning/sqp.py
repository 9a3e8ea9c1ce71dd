"""The SQP run: CasADi's ``sqpmethod`` on the built NLP with the compiled derivatives.

``sqp_derivatives`` turns the derivatives IPOPT gets (``pmplan.planning.derivatives``:
grad_f, jac_g, the upper triangle of the Lagrangian's Hessian) into sqpmethod's
``jac_fg`` (f, grad_f, g, jac_g) and ``hess_lag`` (the full symmetric Hessian, or with
``convexify = "block-reflect"`` that Hessian made positive definite block by block:
``BlockReflect``).

The Lagrangian's Hessian of the transcription is block diagonal, one small block per
point (the chain state there: the dynamics are linear in it, the model's second
derivatives act per point) and per interval with a free duration, and indefinite in
many blocks (the model's curvature times the limits' multipliers and the forces).
sqpmethod's QP solvers need a convex QP. Its own "regularize" adds a multiple of the
identity from a Gershgorin bound of the whole matrix, so large that its steps become
tiny (paper_min_force at 5 intervals: not solved in 200 iterations; tests/test_sqp.py).
pmplan's ``BlockReflect`` replaces each block's eigenvalues by their absolute values
(at least ``convexify_margin``): 6 iterations to IPOPT's optimum there.
"""

from __future__ import annotations

import contextlib
import io
import time
from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from pmplan.planning.progress import ProgressCallback, iteration_callback_options
from pmplan.planning.solver import SolverOutput

__all__ = ["SQP_DEFAULTS", "SQP_QP_SOLVERS", "effective_sqp_options", "run_sqp", "sqp_derivatives"]

#: pmplan's sqpmethod options (the user's options table overrides them): the QP solver
#: qrqp (CasADi's sparse active-set method: the QPs have ~2,000 variables and ~3,000
#: constraints at 50 intervals, too many for the dense ones), the exact Hessian from the
#: compiled per-point Hessians made positive definite block by block (``convexify``:
#: pmplan's option, "block-reflect", or "sqpmethod" for sqpmethod's own
#: ``convexify_strategy``; module docstring), IPOPT's tolerance (pmplan's tol = 1e-6) on
#: the constraint violation and on the Lagrangian's gradient of the scaled NLP.
SQP_DEFAULTS: dict[str, Any] = {
    "qpsol": "qrqp",
    "convexify": "block-reflect",
    "convexify_margin": 1e-6,
    "max_iter": 200,
    "tol_pr": 1e-6,
    "tol_du": 1e-6,
}

#: Warm multipliers below this (absolute, of the scaled NLP) start as zero: an interior
#: point's multipliers of inactive constraints are small but not zero (IPOPT's ~1e-9),
#: and qrqp takes a nonzero one as an active constraint. prs_min_force at 50 intervals,
#: re-solved after a 2 mm / 1 deg change from IPOPT's solution: 2 SQP iterations with
#: them zeroed, over 45 s without (benchmarks/bench_planner.py --sections warm).
WARM_MULTIPLIER_FLOOR = 1e-6

#: The QP solvers sqpmethod may use here: CasADi's general sparse or dense conic
#: plugins. hpipm needs the QP in stage order with only states and controls (the
#: collocation equalities and limits of an interval as its path constraints), which
#: sqpmethod does not give it.
SQP_QP_SOLVERS = ("qrqp", "osqp", "qpoases", "proxqp", "daqp", "highs")

#: Options of the QP solvers that keep their logs quiet (printing nothing at all).
_QUIET_QP: dict[str, dict[str, Any]] = {
    "qrqp": {"print_iter": False, "print_header": False, "print_info": False},
    "osqp": {"osqp": {"verbose": False}},
    "qpoases": {"printLevel": "none"},
    "highs": {"highs": {"output_flag": False}},
}


def effective_sqp_options(user: dict[str, Any], verbose: bool = False) -> dict[str, Any]:
    """The sqpmethod options a solve uses: pmplan's defaults, the log, the user's."""
    log = {"print_iteration": verbose, "print_header": verbose, "print_status": verbose}
    return {**SQP_DEFAULTS, **log, **user}


class BlockReflect(ca.Callback):
    """hess_lag made positive definite block by block: ``hess`` (x, p, lam_f, lam_g) ->
    the symmetric Hessian; its blocks are the connected components of its sparsity
    (block diagonal up to a permutation); each block B = V diag(e) V' becomes
    V diag(max(|e|, margin)) V' (dense blocks in the output's sparsity)."""

    def __init__(self, hess: ca.Function, margin: float):
        ca.Callback.__init__(self)
        from scipy.sparse import csc_matrix, eye
        from scipy.sparse.csgraph import connected_components

        self.hess, self.margin = hess, float(margin)
        sp_h = hess.sparsity_out(0)
        n = sp_h.size1()
        rows, cols = (np.asarray(v, dtype=int) for v in sp_h.get_triplet())
        pattern = csc_matrix((np.ones(rows.size), (rows, cols)), shape=(n, n)) + eye(n)
        _, label = connected_components(pattern, directed=False)
        nz = {(int(r), int(c)): k for k, (r, c) in enumerate(zip(rows, cols, strict=True))}
        by_size: dict[int, list[np.ndarray]] = {}
        for comp in range(int(label.max()) + 1):
            idx = np.flatnonzero(label == comp)
            by_size.setdefault(idx.size, []).append(idx)
        # per block size: the blocks' variables (b, s) and where each dense entry sits
        # in the Hessian's nonzeros (-1: a structural zero)
        self.groups = [np.array(v) for v in by_size.values()]
        self.take = [np.array([[[nz.get((int(i), int(j)), -1) for j in g] for i in g]
                               for g in grp]) for grp in self.groups]  # fmt: skip
        r_out = np.concatenate([np.repeat(g, g.shape[1], axis=1).ravel() for g in self.groups])
        c_out = np.concatenate([np.tile(g, (1, g.shape[1])).ravel() for g in self.groups])
        self.order = np.lexsort((r_out, c_out))
        colind = np.searchsorted(c_out[self.order], np.arange(n + 1))
        self.sp_out = ca.Sparsity(n, n, colind.tolist(), r_out[self.order].tolist())
        self.construct("nlp_hess_l_block_reflect", {})

    def get_n_in(self) -> int:
        return 4

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ["x", "p", "lam_f", "lam_g"][i]

    def get_name_out(self, i: int) -> str:
        return "hess_gamma_x_x"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return self.hess.sparsity_in(i)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return self.sp_out

    def eval(self, arg: Sequence[ca.DM]) -> list[ca.DM]:
        values = np.append(np.asarray(ca.DM(self.hess(*arg)).nonzeros(), float), 0.0)
        out = []
        for take in self.take:
            B = values[take]  # (b, s, s); -1 picks the appended 0
            e, V = np.linalg.eigh(B)
            e = np.maximum(np.abs(e), self.margin)
            out.append(np.einsum("bij,bj,bkj->bik", V, e, V).ravel())
        return [ca.DM(self.sp_out, np.concatenate(out)[self.order])]


def sqp_derivatives(
    derivatives: dict[str, ca.Function], n_w: int, n_g: int, margin: float | None = None
) -> dict[str, Any]:
    """sqpmethod's jac_fg and hess_lag from the compiled grad_f, jac_g and the upper
    triangle of the Hessian (hess_lag) that IPOPT gets; n_w, n_g: the NLP's sizes;
    margin: made positive definite block by block (``BlockReflect``) with eigenvalues at
    least margin, None: the exact Hessian. With the Callback, "callback" holds it (keep
    it alive as long as the Function)."""
    x, p = ca.MX.sym("x", n_w), ca.MX.sym("p", 0)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_g)
    f, grad = derivatives["grad_f"](x, p)
    g, jac = derivatives["jac_g"](x, p)
    jac_fg = ca.Function("nlp_jac_fg", [x, p], [f, grad, g, jac], ["x", "p"],
                         ["f", "grad_f_x", "g", "jac_g_x"])  # fmt: skip
    upper = derivatives["hess_lag"](x, p, lam_f, lam_g)
    full = upper + upper.T - ca.diag(ca.diag(upper))
    hess = ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [full],
                       ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])  # fmt: skip
    if margin is None:
        return {"jac_fg": jac_fg, "hess_lag": hess}
    cb = BlockReflect(hess, margin)
    out = cb(x, p, lam_f, lam_g)
    convex = ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [out],
                         ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])  # fmt: skip
    return {"jac_fg": jac_fg, "hess_lag": convex, "callback": cb}


def nlpsol_options(user: dict[str, Any], verbose: bool) -> dict[str, Any]:
    """nlpsol's options of an sqpmethod solve (without the derivatives): the effective
    options but pmplan's ``convexify`` (and, with block-reflect, ``convexify_margin``),
    the QP solver's quiet options (unless verbose) and no exception on failure."""
    opts = effective_sqp_options(user, verbose)
    if opts.pop("convexify") == "block-reflect":
        opts.pop("convexify_margin", None)
        opts.pop("convexify_strategy", None)
    else:
        opts.setdefault("convexify_strategy", "regularize")
    qp = str(opts["qpsol"])
    qp_opts: dict[str, Any] = {} if verbose else dict(_QUIET_QP.get(qp, {}))
    qp_opts["error_on_fail"] = False  # a failed QP: sqpmethod's status, not an exception
    return {**opts, "qpsol_options": qp_opts, "print_time": False, "error_on_fail": False}


def run_sqp(
    nlp: dict[str, ca.MX],
    derivatives: dict[str, ca.Function],
    user: dict[str, Any],
    verbose: bool,
    bounds: dict[str, np.ndarray],
    x0: np.ndarray,
    lam_x0: np.ndarray | None = None,
    lam_g0: np.ndarray | None = None,
    progress: ProgressCallback | None = None,
) -> SolverOutput:
    """Solve ``nlp`` with sqpmethod from x0 (warm with the multipliers, if both given,
    those below WARM_MULTIPLIER_FLOOR as zero; progress: called with an IterationInfo at
    every iterate, through nlpsol's iteration_callback as for IPOPT):
    pmplan's options, then the user's (checked at load); bounds: lbx, ubx, lbg, ubg.
    stats: CasADi's (return_status, iter_count, t_wall_QP, t_wall_nlp_*...), success
    only when sqpmethod converged."""
    n_w, n_g = int(nlp["x"].numel()), int(nlp["g"].numel())
    opts = nlpsol_options(user, verbose)
    eff = effective_sqp_options(user, verbose)
    margin = float(eff["convexify_margin"]) if eff["convexify"] == "block-reflect" else None
    derivs = sqp_derivatives(derivatives, n_w, n_g, margin)
    keep = derivs.pop("callback", None)  # noqa: F841  (alive while the solver runs)
    opts.update(derivs)
    if progress is not None:
        opts.update(iteration_callback_options(progress, nlp, **bounds))
    solver = ca.nlpsol("pmplan_ocp_sqp", "sqpmethod", nlp, opts)
    args: dict[str, Any] = dict(x0=x0, **bounds)
    if lam_x0 is not None and lam_g0 is not None:
        floor = WARM_MULTIPLIER_FLOOR
        args.update(lam_x0=np.where(np.abs(lam_x0) < floor, 0.0, lam_x0),
                    lam_g0=np.where(np.abs(lam_g0) < floor, 0.0, lam_g0))  # fmt: skip
    t0, c0 = time.perf_counter(), time.process_time()
    buf = io.StringIO()
    try:
        with contextlib.nullcontext() if verbose else contextlib.redirect_stdout(buf):
            sol = solver(**args)
    except RuntimeError as exc:  # e.g. an evaluation error inside the solver
        return SolverOutput.raised(x0, n_g, f"sqpmethod error: {str(exc)[-200:]}", t0)
    elapsed = time.perf_counter() - t0
    try:
        stats = dict(solver.stats())
    except RuntimeError:  # CasADi cannot report a status it did not set: not converged
        stats = {"success": False, "return_status": "sqpmethod: no status", "iter_count": -1}
    stats["t_proc_solve"] = time.process_time() - c0
    stats["success"] = bool(stats.get("success", False))
    return SolverOutput.of(sol, stats, elapsed)
