"""A condensed SQP on dense QPs for fixed-duration problems (``solver = "condensed"``).

For a fixed duration the chain dynamics are linear in the decision vector (a triple
integrator with piecewise-constant jerk, collocated exactly), so the NLP's "dynamics"
block of g fixes every chain state once the start state and the jerks are given:
w = w0 + M v, v the scaled jerks (the "U" block of w). ``CondensedMap`` derives w0, M
from the built NLP itself (the dynamics rows' constant Jacobian, solved for the states
by a sparse LU), and the SQP works in v alone with the NLP's own f, g and derivatives
composed with the map: gradient M' grad_f(w), constraint Jacobian J_g(w) M on the rows
that are not dynamics, the bounds of the states as linear rows of M, the jerk bounds as
simple bounds, the Hessian M' H_L(w) M of the NLP's hess_lag made positive definite
(eigenvalues below a floor raised to it). Each QP is dense (n N variables) and solved by
CasADi's conic "daqp", its objective scaled to order one, on the rows near a bound or
active (a row the step violates is added and the QP solved again). Steps are damped by
a line search on the l1 merit function; the run stops when the condensed KKT
conditions (stationarity, feasibility, inf-norms of the scaled NLP) hold to ``tol``.
The multipliers are mapped back to the NLP's (the dynamics' by the adjoint solve).

The dense products (150 x 1959 at 50 intervals) are too small to gain from BLAS
threads, and on a busy machine OpenBLAS's threads wait for each other (warm re-solves of
0.16-0.17 s against 0.02-0.04 s single-threaded, docs/performance.md): the run holds
BLAS to one thread (threadpoolctl), whatever the process's setting.
"""

from __future__ import annotations

import time
import weakref
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from threadpoolctl import ThreadpoolController

from pmplan.planning.progress import IterationInfo
from pmplan.planning.solver import SolverOutput
from pmplan.planning.solver_options import SolverOptionError

if TYPE_CHECKING:
    from pmplan.planning.progress import ProgressCallback
    from pmplan.planning.transcription import CollocationNLP

__all__ = [
    "CONDENSED_DEFAULTS",
    "CondensedMap",
    "check_condensed_options",
    "condensed_map",
    "effective_condensed_options",
    "hessian_chunks",
    "run_condensed",
]

#: The options of the condensed SQP (the problem's [ipopt] table holds them):
#: tol: stationarity and feasibility (inf-norms, scaled NLP); max_iter: SQP iterations;
#: screen: rows whose linearization is within this distance of a bound (scaled) enter
#: the QP; hessian_floor: eigenvalue floor of the condensed Hessian relative to its largest;
#: qp_primal_tol: daqp's primal tolerance; print_level: 0 silent, 1 a line per iteration.
CONDENSED_DEFAULTS: dict[str, Any] = {
    "tol": 1e-6,
    "max_iter": 100,
    "screen": 0.02,
    "hessian_floor": 1e-6,
    "qp_primal_tol": 1e-10,
    "print_level": 0,
}

#: The NLP blocks the map covers: anything else (H, design, epigraphs, Y) is refused.
MAPPED_BLOCKS = ("X", "X_end", "U")
#: Line search: sufficient decrease, smallest step, merit weight margin over the multipliers.
ARMIJO = 1e-4
MIN_STEP = 1e-8
MERIT_MARGIN = 1.1
#: Multipliers of a warm start below this (relative to the largest) start as zero.
WARM_LAM_FLOOR = 1e-6
#: A step violating an unscreened row by more than this (scaled) adds the row.
SCREEN_VIOLATION = 1e-9
#: Two bounded states are one (their rows of w0, M agree to these decimals).
DUPLICATE_DIGITS = 12
#: Largest bound daqp is given (CasADi's infinity stands for none).
BIG = 1e20


def effective_condensed_options(user: dict[str, Any], verbose: bool = False) -> dict[str, Any]:
    """pmplan's defaults (CONDENSED_DEFAULTS), then the user's; verbose: print_level 1."""
    return {**CONDENSED_DEFAULTS, **({"print_level": 1} if verbose else {}), **user}


def check_condensed_options(options: dict[str, Any]) -> None:
    """SolverOptionError naming the first unknown option or a value of the wrong kind."""
    for key, value in options.items():
        if key not in CONDENSED_DEFAULTS:
            known = ", ".join(CONDENSED_DEFAULTS)
            raise SolverOptionError(str(key), value, f"not an option of the condensed SQP "
                                    f"(known: {known})")  # fmt: skip
        integer = isinstance(CONDENSED_DEFAULTS[key], int)
        kind = int if integer else int | float
        if isinstance(value, bool) or not isinstance(value, kind) or not 0 <= value < np.inf:
            what = "a non-negative integer" if integer else "a finite non-negative number"
            raise SolverOptionError(key, value, f"expected {what}")


@dataclass
class CondensedMap:
    """w = w0 + M v on the NLP's scaled decision vector (n_w,), v = w[u_index] (n_u,).

    state_index: the entries of w fixed by the dynamics (the states after the start);
    start_index: the fixed start state; dyn_rows / other_rows: the rows of g in / not in
    the dynamics block; A_state: the dynamics' Jacobian in the states (sparse, square)
    and lu its factorization (for the dynamics' multipliers)."""

    w0: np.ndarray
    M: np.ndarray
    u_index: np.ndarray
    state_index: np.ndarray
    start_index: np.ndarray
    dyn_rows: np.ndarray
    other_rows: np.ndarray
    A_state: sp.csc_matrix
    lu: Any
    chunks: list[tuple[np.ndarray, int]] | None = None

    def w(self, v: np.ndarray) -> np.ndarray:
        """The NLP's decision vector (n_w,) of the scaled jerks v (n_u,)."""
        return self.w0 + self.M @ v


def _indices(nlp: CollocationNLP, name: str) -> np.ndarray:
    s = nlp.layout[name].slice
    return np.arange(s.start, s.stop)


def condensed_map(nlp: CollocationNLP) -> CondensedMap:
    """The affine map of a fixed-duration NLP (module docstring); ValueError if the NLP
    has blocks outside MAPPED_BLOCKS, a start state not fixed by its bounds or dynamics
    that do not determine the states."""
    extra = [b.name for b in nlp.layout if b.name not in MAPPED_BLOCKS]
    if extra:
        raise ValueError(f"the condensed SQP maps the blocks {MAPPED_BLOCKS}, not {extra}")
    n_w = nlp.n_variables
    X = _indices(nlp, "X")
    nx = nlp.layout["X"].rows
    start = X[:nx]  # column 0 of X: the start state (column-major block)
    if not np.array_equal(nlp.lbx[start], nlp.ubx[start]):
        raise ValueError("the condensed SQP needs the start state fixed by the bounds")
    states = np.concatenate([X[nx:], _indices(nlp, "X_end")])
    u = _indices(nlp, "U")
    ds = nlp.constraints["dynamics"].slice
    dyn = np.arange(ds.start, ds.stop)
    other = np.setdiff1d(np.arange(nlp.n_constraints), dyn)
    p = np.zeros(0)
    g0, J = nlp.derivatives["jac_g"](nlp.x0, p)
    J_dyn = sp.csc_matrix(J.sparse())[dyn, :]
    b = np.asarray(g0).ravel()[dyn] - J_dyn @ nlp.x0  # g_dyn(w) = J_dyn w + b (linear)
    A_state = sp.csc_matrix(J_dyn[:, states])
    if A_state.shape[0] != A_state.shape[1]:
        raise ValueError(f"dynamics rows {A_state.shape[0]} != states {A_state.shape[1]}")
    lu = spla.splu(A_state)
    w0 = np.zeros(n_w)
    w0[start] = nlp.lbx[start]
    M = np.zeros((n_w, u.size))
    M[u, np.arange(u.size)] = 1.0
    w0[states] = lu.solve(-(b + J_dyn[:, start] @ w0[start]))
    M[states] = lu.solve(-np.asarray(J_dyn[:, u].todense()))
    return CondensedMap(w0, M, u, states, start, dyn, other, A_state, lu)


def hessian_chunks(H: sp.spmatrix, M: np.ndarray) -> list[tuple[np.ndarray, int]]:
    """The rows of w where H (n_w, n_w; symmetric, its sparsity) has entries, in chunks of
    rows (a chunk's rows, c) whose rows of M and of H M vanish beyond column c (the
    jerks up to the rows' interval): M' H M = sum over chunks of
    M[rows, :c]' (H M)[rows, :c]. Chunks by c; from the sparsity, exact."""
    Hs = sp.csr_matrix(H)
    rows = np.flatnonzero(np.diff(Hs.indptr) > 0)
    nz = M != 0.0
    last_m = np.where(nz.any(axis=1), M.shape[1] - np.argmax(nz[:, ::-1], axis=1), 0)
    pattern = sp.csr_matrix((np.ones(Hs.nnz), Hs.indices, Hs.indptr), shape=Hs.shape)
    reach = np.asarray(pattern @ nz.astype(float)) != 0.0  # where H M can be nonzero
    last_hm = np.where(reach.any(axis=1), M.shape[1] - np.argmax(reach[:, ::-1], axis=1), 0)
    c = np.maximum(last_m, last_hm)[rows]
    return [(rows[c == k], int(k)) for k in np.unique(c) if k > 0]


@dataclass(frozen=True)
class _Pattern:
    """A CasADi sparsity as scipy's CSC arrays: a DM of it to a scipy matrix from its
    nonzeros (column-major, as CasADi stores them) without DM.sparse()'s conversion."""

    row: np.ndarray
    colind: np.ndarray
    shape: tuple[int, int]

    @classmethod
    def of(cls, sparsity: ca.Sparsity) -> _Pattern:
        shape = (int(sparsity.size1()), int(sparsity.size2()))
        return cls(np.array(sparsity.row()), np.array(sparsity.colind()), shape)

    def matrix(self, value: ca.DM) -> sp.csc_matrix:
        """``value`` (of this sparsity) as a scipy CSC matrix."""
        data = np.asarray(value.nonzeros())
        return sp.csc_matrix((data, self.row, self.colind), shape=self.shape)


@dataclass
class _Rows:
    """The condensed constraints at v: values c (k,), bounds lo, hi (k,), Jacobian A (k, n_u)."""

    c: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    A: np.ndarray

    def violation(self) -> np.ndarray:
        return np.maximum(self.lo - self.c, 0.0) + np.maximum(self.c - self.hi, 0.0)


class _Condensed:
    """The NLP in v: evaluations, condensing, the screened QP, the multipliers back."""

    def __init__(self, nlp: CollocationNLP, cm: CondensedMap, opts: dict[str, Any]):
        self.nlp, self.cm, self.opts = nlp, cm, opts
        w = nlp.nlp["x"]
        self.fg = ca.Function("condensed_fg", [w], [nlp.nlp["f"], nlp.nlp["g"]])
        self.p = np.zeros(0)
        # the states with a finite bound: linear rows M[i] v + w0[i] in [lbx, ubx], one
        # per distinct state (Radau's X_k+1,0 is X_k at tau = 1, X_end the last of them:
        # one row with the intersection of their bounds, a QP of independent rows)
        s = cm.state_index
        s = s[np.isfinite(nlp.lbx[s]) | np.isfinite(nlp.ubx[s])]
        key = np.round(np.column_stack([cm.w0[s], cm.M[s]]), DUPLICATE_DIGITS)
        _, first, group = np.unique(key, axis=0, return_index=True, return_inverse=True)
        group = group.ravel()
        self.bound_index = s[first]
        self.lbx_b = np.full(first.size, -np.inf)
        self.ubx_b = np.full(first.size, np.inf)
        np.maximum.at(self.lbx_b, group, nlp.lbx[s])
        np.minimum.at(self.ubx_b, group, nlp.ubx[s])
        self.A_bound = cm.M[self.bound_index]
        self.lo_v = np.maximum(nlp.lbx[cm.u_index], -BIG)
        self.hi_v = np.minimum(nlp.ubx[cm.u_index], BIG)
        self.lbg, self.ubg = nlp.lbg[cm.other_rows], nlp.ubg[cm.other_rows]
        self.n_u = cm.u_index.size
        self.n_rows = cm.other_rows.size + self.bound_index.size
        self.jac_pattern = _Pattern.of(nlp.derivatives["jac_g"].sparsity_out(1))
        self.hess_pattern = _Pattern.of(nlp.derivatives["hess_lag"].sparsity_out(0))
        self.qps: dict[int, ca.Function] = {}
        self.slots = np.zeros(0, dtype=int)
        self.in_slot = np.zeros(self.n_rows, dtype=bool)
        self.cap = 256
        self.n_qp = 0
        self.t_qp = 0.0

    def values(self, w: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """(f, the other rows of g, the bounded states) at w."""
        f, g = self.fg(w)
        g_o = np.asarray(g).ravel()[self.cm.other_rows]
        return float(f), g_o, w[self.bound_index]

    def violation(self, g_o: np.ndarray, x_b: np.ndarray) -> np.ndarray:
        """The violations (n_rows,) of the other rows' values g_o and the bounded states x_b."""
        rows = np.maximum(self.lbg - g_o, 0.0) + np.maximum(g_o - self.ubg, 0.0)
        bounds = np.maximum(self.lbx_b - x_b, 0.0) + np.maximum(x_b - self.ubx_b, 0.0)
        return np.concatenate([rows, bounds])

    def linearize(self, w: np.ndarray) -> tuple[float, np.ndarray, _Rows, sp.csr_matrix]:
        """(f, M' grad_f, the rows, the full Jacobian of g (sparse)) at w."""
        f, grad = self.nlp.derivatives["grad_f"](w, self.p)
        g, J = self.nlp.derivatives["jac_g"](w, self.p)
        Jg = self.jac_pattern.matrix(J).tocsr()
        g_o = np.asarray(g).ravel()[self.cm.other_rows]
        A_o = Jg[self.cm.other_rows] @ self.cm.M
        rows = _Rows(
            np.concatenate([g_o, w[self.bound_index]]),
            np.concatenate([self.lbg, self.lbx_b]),
            np.concatenate([self.ubg, self.ubx_b]),
            np.vstack([A_o, self.A_bound]),
        )
        return float(f), self.cm.M.T @ np.asarray(grad).ravel(), rows, Jg

    def hessian(self, w: np.ndarray, lam_o: np.ndarray) -> np.ndarray:
        """M' H_L M (n_u, n_u), its eigenvalues raised to hessian_floor times the largest;
        the dynamics (linear) get zero multipliers. The product by row chunks
        (``hessian_chunks``): a state depends on the jerks up to its interval only."""
        lam_g = np.zeros(self.nlp.n_constraints)
        lam_g[self.cm.other_rows] = lam_o
        Hu = self.hess_pattern.matrix(self.nlp.derivatives["hess_lag"](w, self.p, 1.0, lam_g))
        H = Hu + Hu.T - sp.diags(Hu.diagonal())  # hess_lag gives the upper triangle U
        M = self.cm.M
        if self.cm.chunks is None:
            self.cm.chunks = hessian_chunks(H, M)
        HM = np.asarray(H @ M)
        Hc = np.zeros((self.n_u, self.n_u))
        for rows, c in self.cm.chunks:
            Hc[:c, :c] += M[rows, :c].T @ HM[rows, :c]
        Hc = 0.5 * (Hc + Hc.T)
        ev, V = np.linalg.eigh(Hc)
        floor = float(self.opts["hessian_floor"]) * max(float(ev.max()), 1e-12)
        return np.asarray((V * np.maximum(ev, floor)) @ V.T)

    def _qp(self, rows: int) -> tuple[ca.Function, int]:
        """A daqp conic of capacity >= rows (slots padded with free rows)."""
        cap = self.cap
        while cap < rows:
            cap *= 2
        cap = min(cap, self.n_rows)
        if cap not in self.qps:
            opts: dict[str, Any] = {
                "error_on_fail": False,
                "daqp": {"primal_tol": float(self.opts["qp_primal_tol"])},
            }
            sh = {"h": ca.Sparsity.dense(self.n_u, self.n_u), "a": ca.Sparsity.dense(cap, self.n_u)}
            self.qps[cap] = ca.conic("condensed_qp", "daqp", sh, opts)
        return self.qps[cap], cap

    def solve_qp(
        self, H: np.ndarray, g: np.ndarray, rows: _Rows, lbx: np.ndarray, ubx: np.ndarray,
        lam_a: np.ndarray, lam_x: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:  # fmt: skip
        """The step dv, the multipliers (lam_a (n_rows,), lam_x (n_u,)) and success, on
        the screened rows (module docstring); the objective scaled by 1 / max diag H."""
        sH = 1.0 / max(float(np.max(np.diag(H))), 1e-300)
        lba = np.maximum(rows.lo - rows.c, -BIG)
        uba = np.minimum(rows.hi - rows.c, BIG)
        screen = float(self.opts["screen"])
        sel = (lba == uba) | (-lba < screen) | (uba < screen) | (lam_a != 0)
        for _ in range(rows.c.size + 1):
            new = np.flatnonzero(sel & ~self.in_slot)
            if new.size:  # rows keep their slot from iteration to iteration
                self.in_slot[new] = True
                self.slots = np.concatenate([self.slots, new])
            idx = self.slots
            k = idx.size
            qp, cap = self._qp(k)
            A = np.zeros((cap, self.n_u))
            A[:k] = rows.A[idx]
            lo, hi, la0 = np.full(cap, -np.inf), np.full(cap, np.inf), np.zeros(cap)
            lo[:k], hi[:k], la0[:k] = lba[idx], uba[idx], lam_a[idx] * sH
            t_qp = time.perf_counter()
            sol = qp(h=H * sH, g=g * sH, a=A, lba=lo, uba=hi, lbx=lbx, ubx=ubx, lam_a0=la0,
                     lam_x0=lam_x * sH)  # fmt: skip
            self.t_qp += time.perf_counter() - t_qp
            self.n_qp += 1
            dv = np.asarray(sol["x"]).ravel()
            r = rows.A @ dv
            bad = ((r > uba + SCREEN_VIOLATION) | (r < lba - SCREEN_VIOLATION)) & ~self.in_slot
            if not bad.any():
                break
            sel |= bad
        la = np.zeros(rows.c.size)
        la[idx] = np.asarray(sol["lam_a"]).ravel()[:k] / sH
        lx = np.asarray(sol["lam_x"]).ravel() / sH
        if not qp.stats()["success"] and int(self.opts["print_level"]) > 0:
            print("condensed QP:", qp.stats().get("return_status"), k, "rows")
        return dv, la, lx, bool(qp.stats()["success"])

    def nlp_multipliers(
        self, w: np.ndarray, Jg: sp.csr_matrix, lam_a: np.ndarray, lam_v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(lam_x (n_w,), lam_g (n_g,)) of the NLP (CasADi's signs) from the condensed
        ones: the other rows' and bounds' directly, the dynamics' from the states'
        stationarity (A_state' lam_dyn = -(grad_f + J_o' lam_o + lam_x) on the states),
        the fixed start's bound multipliers from its stationarity."""
        cm, n_o = self.cm, self.cm.other_rows.size
        _, grad = self.nlp.derivatives["grad_f"](w, self.p)
        lam_g = np.zeros(self.nlp.n_constraints)
        lam_g[cm.other_rows] = lam_a[:n_o]
        lam_x = np.zeros(self.nlp.n_variables)
        lam_x[self.bound_index] = lam_a[n_o:]
        lam_x[cm.u_index] = lam_v
        r = np.asarray(grad).ravel() + Jg.T @ lam_g + lam_x
        lam_g[cm.dyn_rows] = cm.lu.solve(-r[cm.state_index], trans="T")
        r = np.asarray(grad).ravel() + Jg.T @ lam_g + lam_x
        lam_x[cm.start_index] = -r[cm.start_index]
        return lam_x, lam_g

    def warm_multipliers(
        self, lam_x0: np.ndarray | None, lam_g0: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The QP's starting multipliers (n_rows,), (n_u,) from the NLP's (zero without;
        those below WARM_LAM_FLOOR of the largest start as zero)."""
        if lam_x0 is None or lam_g0 is None:
            return np.zeros(self.n_rows), np.zeros(self.n_u)
        la = np.concatenate([lam_g0[self.cm.other_rows], lam_x0[self.bound_index]])
        lx = np.array(lam_x0[self.cm.u_index], float)
        big = max(float(np.max(np.abs(la), initial=0.0)), float(np.max(np.abs(lx), initial=0.0)))
        la[np.abs(la) < WARM_LAM_FLOOR * big] = 0.0
        lx[np.abs(lx) < WARM_LAM_FLOOR * big] = 0.0
        return la, lx


_MAPS: dict[int, tuple[Any, CondensedMap]] = {}


def cached_map(nlp: CollocationNLP) -> CondensedMap:
    """condensed_map(nlp), kept for the NLP's lifetime (re-solves of one NLP)."""
    key = id(nlp)
    hit = _MAPS.get(key)
    if hit is not None and hit[0]() is nlp:
        return hit[1]
    cm = condensed_map(nlp)
    _MAPS[key] = (weakref.ref(nlp, lambda _, key=key: _MAPS.pop(key, None)), cm)  # type: ignore[misc]
    return cm


_BLAS: list[ThreadpoolController] = []


def _blas() -> ThreadpoolController:
    """The BLAS libraries loaded (found once, on the first run)."""
    if not _BLAS:
        _BLAS.append(ThreadpoolController())
    return _BLAS[0]


def run_condensed(
    nlp: CollocationNLP,
    user: dict[str, Any],
    verbose: bool,
    x0: np.ndarray,
    lam_x0: np.ndarray | None = None,
    lam_g0: np.ndarray | None = None,
    progress: ProgressCallback | None = None,
) -> SolverOutput:
    """The condensed SQP (module docstring) on ``nlp`` from x0's jerks (warm with the
    multipliers when both are given); progress: called with an IterationInfo at every
    iterate (the scaled NLP's objective and largest violation; the dynamics hold by
    construction, the jerks' bounds by clipping). x: the full scaled w; lam_x, lam_g: the NLP's
    multipliers; stats: success, return_status, iter_count, qp_solves (with the re-solves
    of screening), qp_rows (the rows that entered a QP), t_wall_QP [s], t_proc_solve [s]."""
    with _blas().limit(limits=1, user_api="blas"):
        return _run_condensed(nlp, user, verbose, x0, lam_x0, lam_g0, progress)


def _run_condensed(
    nlp: CollocationNLP,
    user: dict[str, Any],
    verbose: bool,
    x0: np.ndarray,
    lam_x0: np.ndarray | None,
    lam_g0: np.ndarray | None,
    progress: ProgressCallback | None = None,
) -> SolverOutput:
    """``run_condensed`` with BLAS at one thread."""
    t0, c0 = time.perf_counter(), time.process_time()
    opts = effective_condensed_options(user, verbose)
    cm = cached_map(nlp)
    cd = _Condensed(nlp, cm, opts)
    tol, log = float(opts["tol"]), int(opts["print_level"]) > 0
    v = np.clip(x0[cm.u_index], cd.lo_v, cd.hi_v)
    lam_a, lam_x = cd.warm_multipliers(lam_x0, lam_g0)
    nu, status, it = 1.0, "Maximum_Iterations_Exceeded", 0
    w = cm.w(v)
    f, grad, rows, Jg = cd.linearize(w)
    # a warm start's multipliers of rows and jerks farther than `screen` from their bounds
    # start as zero (an interior point leaves them small but nonzero: each would enter
    # the QP as if active)
    screen = float(opts["screen"])
    lam_a[(rows.c - rows.lo > screen) & (rows.hi - rows.c > screen)] = 0.0
    lam_x[(v - cd.lo_v > screen) & (cd.hi_v - v > screen)] = 0.0
    for it in range(int(opts["max_iter"]) + 1):
        viol = rows.violation()
        stat = grad + rows.A.T @ lam_a + lam_x
        kkt, pr = float(np.max(np.abs(stat))), float(np.max(viol, initial=0.0))
        if log:
            print(f"condensed {it:3d} f={f:.10g} stat={kkt:.2e} viol={pr:.2e} qps={cd.n_qp}")
        if progress is not None:
            progress(IterationInfo(it, f, pr, time.perf_counter() - t0))
        if kkt <= tol and pr <= tol and (it > 0 or lam_x0 is not None):
            status = "Solve_Succeeded"
            break
        if it == int(opts["max_iter"]):
            break
        H = cd.hessian(w, lam_a[: cm.other_rows.size])
        dv, la, lx, ok = cd.solve_qp(H, grad, rows, cd.lo_v - v, cd.hi_v - v, lam_a, lam_x)
        if not ok:
            status = "QP_Failed"
            break
        nu = max(nu, MERIT_MARGIN * float(np.max(np.abs(np.concatenate([la, lx])), initial=0.0)))
        phi0 = f + nu * float(np.sum(viol))
        slope = float(grad @ dv) - nu * float(np.sum(viol))
        alpha = 1.0
        while True:
            wt = cm.w(v + alpha * dv)
            ft, g_o, x_b = cd.values(wt)
            phit = ft + nu * float(np.sum(cd.violation(g_o, x_b)))
            if phit <= phi0 + ARMIJO * alpha * min(slope, 0.0):
                break
            alpha *= 0.5
            if alpha < MIN_STEP:
                break
        if alpha < MIN_STEP:
            status = "Line_Search_Failed"
            break
        v = np.clip(v + alpha * dv, cd.lo_v, cd.hi_v)  # daqp's bounds hold to its tolerance
        lam_a = lam_a + alpha * (la - lam_a)
        lam_x = lam_x + alpha * (lx - lam_x)
        w = cm.w(v)
        f, grad, rows, Jg = cd.linearize(w)
    lam_xw, lam_gw = cd.nlp_multipliers(w, Jg, lam_a, lam_x)
    stats: dict[str, Any] = {
        "success": status == "Solve_Succeeded",
        "return_status": status,
        "iter_count": it,
        "qp_solves": cd.n_qp,
        "qp_rows": int(cd.slots.size),
        "t_wall_QP": cd.t_qp,
        "t_proc_solve": time.process_time() - c0,
    }
    return SolverOutput(w, lam_xw, lam_gw, f, stats, time.perf_counter() - t0)
