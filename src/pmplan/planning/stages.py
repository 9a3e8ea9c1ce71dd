"""The NLP in stage order, for fatrop (a structure-exploiting interior-point method).

fatrop wants the decision vector as [x_0 u_0 x_1 u_1 ... x_N u_N] and the constraints
as [dyn_0 path_0 dyn_1 path_1 ... path_N], where dyn_k: x_k+1 = f_k(x_k, u_k) (with
the identity on x_k+1) and path_k depends on x_k, u_k only, and a Hessian block
diagonal by stage. Here stage k < N is interval k: its state x_k is the chain state at
tau_0 (3n), its "controls" u_k the other collocation states, the jerk (and, with
lifted outputs, Y at the points of the interval); dyn_k is the continuity equality, path_k the
collocation equalities and the limits at its points. Stage N: x_N the final state (u_N:
the lifted outputs there, if any). ``StageOrder`` is the permutation of the built (block-ordered)
NLP; the NLP itself is unchanged.

Globals are per-stage states tied stage to stage: a free duration's interval lengths
H_k (x_k, k < N; H_k+1 - H_k = 0 in dyn_k) and, when the layout is built for fatrop,
the epigraph variables' copies peak_k (k = 0..N).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

if TYPE_CHECKING:
    from pmplan.planning.transcription import CollocationNLP


class StageStructureError(ValueError):
    """The NLP has variables or constraints that couple stages."""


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


def stage_order(nlp: CollocationNLP) -> StageOrder:
    """The stage order of ``nlp`` (StageStructureError naming a block that couples stages).

    x_k: the chain state at tau_0 of interval k (X_end for k = N), then the interval
    length H_k (free duration, k < N) and the epigraph copies peak_k, dpeak_k; dyn_k:
    continuity, H_k+1 - H_k, peak_k+1 - peak_k, dpeak_k+1 - dpeak_k (as x_k+1 is laid out).
    """
    lay, cons = nlp.layout, nlp.constraints
    N = nlp.problem.transcription.intervals
    bad = [b for b in ("peak", "dpeak") if b in lay and lay[b].cols != N + 1]
    if bad:
        raise StageStructureError(f"fatrop: the variables {bad} couple every stage")
    pstage = nlp.grid.stage_of_points()
    X, U = lay["X"], lay["U"]
    nx_, d1 = X.rows, X.cols // N

    def cols(block_start: int, rows: int, c: np.ndarray) -> list[int]:
        return [int(block_start + rows * j + i) for j in c for i in range(rows)]

    def copies(k: int) -> list[int]:
        out = [lay["H"].start + k] if "H" in lay and k < N else []
        return out + [lay[b].start + k for b in ("peak", "dpeak") if b in lay]

    perm: list[int] = []
    nx, nu = [], []
    for k in range(N + 1):
        if k < N:
            xs = cols(X.start, nx_, np.array([k * d1])) + copies(k)
            us = cols(X.start, nx_, np.arange(k * d1 + 1, (k + 1) * d1))
            us += cols(U.start, U.rows, np.array([k]))
        else:
            xs = list(range(lay["X_end"].start, lay["X_end"].start + nx_)) + copies(N)
            us = []
        if "Y" in lay:  # lifted outputs: those at the stage's points
            us += cols(lay["Y"].start, lay["Y"].rows, np.flatnonzero(pstage == k))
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
        if "tied_lengths" in cons and k < N - 1:
            gap[k].append(cons["tied_lengths"].start + k)
        gap[k] += [cons[f"{b}_ties"].start + k for b in ("peak", "dpeak") if b in lay]
    for b in cons:
        if b.name == "dynamics" or b.name == "tied_lengths" or b.name.endswith("_ties"):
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


def hessian_couplings(nlp: CollocationNLP, order: StageOrder) -> list[tuple[int, int]]:
    """The entries (i, j) (stage-ordered indices, i < j) of the objective's Hessian outside
    the diagonal blocks (nx_k + nu_k) of the stages: CasADi's fatrop interface keeps only
    those blocks and drops the rest without a word. The constraints cannot couple: a
    path row that depends on another stage, or a dynamics row not linear in x_k+1 with
    the identity, is refused by the interface itself. E.g. a free duration with an
    integral objective under Radau: h_k (stage k) weights the last point of interval k,
    stage k+1's state."""
    w = nlp.nlp["x"]
    sp = ca.jacobian_sparsity(ca.gradient(nlp.nlp["f"], w), w)
    rows, cols = sp.get_triplet()
    inv = np.empty(order.perm.size, dtype=int)
    inv[order.perm] = np.arange(order.perm.size)
    sizes = np.asarray(order.nx) + np.asarray(order.nu)
    stage = np.repeat(np.arange(sizes.size), sizes)
    i, j = inv[np.asarray(rows, dtype=int)], inv[np.asarray(cols, dtype=int)]
    off = (stage[i] != stage[j]) & (i < j)
    return sorted({(int(a), int(b)) for a, b in zip(i[off], j[off], strict=True)})


def check_stages(nlp: CollocationNLP) -> None:
    """ConfigError naming the problem file if fatrop cannot take ``nlp`` (a block that
    couples stages, or an objective whose Hessian does: ``hessian_couplings``)."""
    from pmplan.errors import ConfigError

    try:
        order = stage_order(nlp)
        coupled = hessian_couplings(nlp, order)
        if coupled:
            raise StageStructureError(
                f"fatrop: the objective couples stage variables (e.g. {coupled[0]} in stage "
                "order, of a free duration with an integral objective), which fatrop's "
                "stage-wise Hessian would drop"
            )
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
