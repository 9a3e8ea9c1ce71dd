"""The NLP in stage order, for fatrop (a structure-exploiting interior-point method).

fatrop wants the decision vector as [x_0 u_0 x_1 u_1 ... x_N u_N] and the constraints
as [dyn_0 path_0 dyn_1 path_1 ... path_N], where dyn_k: x_k+1 = f_k(x_k, u_k) (with
the identity on x_k+1) and path_k depends on x_k, u_k only, and a Hessian block
diagonal by stage. Here stage k < N is interval k: its state x_k is the chain state at
tau_0 (3n), its "controls" u_k the other collocation states, the jerk and the lifted
outputs Y at the points of the interval; dyn_k is the continuity equality, path_k the
collocation equalities and the limits at its points. Stage N: x_N the final state, u_N
the outputs Y there. ``StageOrder`` is the permutation of the built (block-ordered)
NLP; the NLP itself is unchanged.

Globals (a free duration's interval lengths, the epigraph variables of peak objectives)
couple all stages; fatrop needs them as per-stage states tied stage to stage, which is
not done here: such problems are refused with a clear error.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

if TYPE_CHECKING:
    from pmplan.planning.transcription import CollocationNLP

#: Blocks of the decision vector fatrop cannot take (they couple every stage).
GLOBAL_BLOCKS = ("H", "peak", "dpeak")


class StageStructureError(ValueError):
    """The NLP has variables or constraints that couple stages (see GLOBAL_BLOCKS)."""


@dataclass(frozen=True)
class StageOrder:
    """perm (n_w,): w index of each stage-ordered variable; gperm (n_g,): g index of each
    stage-ordered constraint; nx, nu, ng (N+1,): fatrop's stage sizes."""

    perm: np.ndarray
    gperm: np.ndarray
    nx: list[int]
    nu: list[int]
    ng: list[int]

    @property
    def N(self) -> int:
        """Number of stages minus one."""
        return len(self.nx) - 1


def _point_stage(nlp: CollocationNLP) -> np.ndarray:
    """The stage (n_pts,) of every point of the grid."""
    grid = nlp.grid
    N, per = grid.index.shape[0], grid.end_index // grid.index.shape[0]
    stage = np.empty(grid.n_pts, dtype=int)
    stage[: grid.end_index] = np.repeat(np.arange(N), per)
    stage[grid.end_index] = N
    nmid = grid.mid.shape[0]
    stage[grid.end_index + 1 :] = np.repeat(np.arange(N), nmid)
    return stage


def stage_order(nlp: CollocationNLP) -> StageOrder:
    """The stage order of ``nlp`` (StageStructureError naming a coupling block)."""
    lay, cons = nlp.layout, nlp.constraints
    bad = [b for b in GLOBAL_BLOCKS if b in lay]
    if bad:
        raise StageStructureError(
            f"fatrop: the variables {bad} couple every stage (free duration or peak "
            'objective); solve this problem with solver = "ipopt"'
        )
    N = nlp.problem.transcription.intervals
    pstage = _point_stage(nlp)
    X, U, Y = lay["X"], lay["U"], lay["Y"]
    nx_, d1 = X.rows, X.cols // N
    m = Y.rows

    def cols(block_start: int, rows: int, c: np.ndarray) -> list[int]:
        return [int(block_start + rows * j + i) for j in c for i in range(rows)]

    perm: list[int] = []
    nx, nu = [], []
    for k in range(N):
        xs = cols(X.start, nx_, np.array([k * d1]))
        us = cols(X.start, nx_, np.arange(k * d1 + 1, (k + 1) * d1))
        us += cols(U.start, U.rows, np.array([k]))
        us += cols(Y.start, m, np.flatnonzero(pstage == k))
        perm += xs + us
        nx.append(len(xs))
        nu.append(len(us))
    xs = list(range(lay["X_end"].start, lay["X_end"].start + nx_))
    us = cols(Y.start, m, np.flatnonzero(pstage == N))
    perm += xs + us
    nx.append(len(xs))
    nu.append(len(us))

    dyn = cons["dynamics"]
    coll_rows = dyn.rows - nx_
    path: list[list[int]] = [[] for _ in range(N + 1)]
    gap: list[list[int]] = []
    for k in range(N):
        base = dyn.start + dyn.rows * k
        path[k] += list(range(base, base + coll_rows))
        gap.append(list(range(base + coll_rows, base + dyn.rows)))
    for b in cons:
        if b.name == "dynamics":
            continue
        if b.cols != nlp.grid.n_pts:
            raise StageStructureError(f"fatrop: the constraint block {b.name!r} couples stages")
        for c in range(b.cols):
            path[pstage[c]] += list(range(b.start + b.rows * c, b.start + b.rows * (c + 1)))
    gperm: list[int] = []
    for k in range(N):
        gperm += gap[k] + path[k]
    gperm += path[N]
    ng = [len(p) for p in path]
    return StageOrder(np.array(perm), np.array(gperm), nx, nu, ng)


def check_stages(nlp: CollocationNLP) -> None:
    """ConfigError naming the problem file if fatrop cannot take ``nlp``."""
    from pmplan.errors import ConfigError

    try:
        stage_order(nlp)
    except StageStructureError as exc:
        raise ConfigError(nlp.problem.source, "transcription.solver", "fatrop", str(exc)) from None


def staged_nlp(nlp: dict[str, ca.MX], order: StageOrder) -> dict[str, ca.MX]:
    """The same NLP in v = w[perm] with g permuted by gperm (derivatives by CasADi's AD)."""
    w = nlp["x"]
    n_w = w.numel()
    inv = np.empty(n_w, dtype=int)
    inv[order.perm] = np.arange(n_w)
    v = ca.MX.sym("v", n_w)
    f, g = ca.Function("fg", [w], [nlp["f"], nlp["g"]])(v[list(inv)])
    return {"x": v, "f": f, "g": g[list(order.gperm)]}
