"""First and second derivatives of the NLP for IPOPT, from the compiled point function.

The model enters the NLP only through the point function P (``pmplan.planning.points``)
at the grid's points: Y = P(Zp) / y_scale, Zp = A w (the chain states, and the design
parameters, linear in w). Everything else (dynamics, limits, objective) is simple in
(w, Y) and gets its derivatives from CasADi's AD; P's come from its compiled per-point
Jacobian JP and Hessian HP (one dense block per point), joined by the chain rule:

* lifted (``lifted_derivatives``): Y is a block of w with Y - P(Zp) / y_scale = 0 as
  equalities (a larger, simpler NLP);
* inline (``inline_derivatives``): Y is replaced by P(Zp) / y_scale (a smaller NLP:
  the KKT system has no Y and no lifted equalities), with

      dg/dw = g_w + g_Y T,    T = dY/dw = diag(1 / y_scale) blockdiag(JP) A,
      d2L/dw2 = L_ww + L_wY T + T' L_Yw + T' L_YY T + A' blockdiag(HP(mu)) A,

  mu = dL/dY / y_scale at each point (L = lam_f f + lam_g . g).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from pmplan.planning.layout import Block
from pmplan.planning.points import ChainPointFunctions

__all__ = ["inline_derivatives", "lifted_derivatives", "point_inputs"]


def point_inputs(w: Any, Zp: Any, w_mx: ca.MX | None = None) -> tuple[ca.DM, ca.MX]:
    """(A, Zw): the constant sparse A = d vec(Zp) / dw (Zp is linear in w; SX or MX) and
    Zp rebuilt as reshape(A w_mx) (nz, n_pts) in the MX vector w_mx (default: w), so
    that P's inputs are one product."""
    nz, n_pts = Zp.shape
    A = ca.Function("A", [w], [ca.jacobian(ca.vec(Zp), w)])(ca.DM.zeros(w.shape))
    A = ca.sparsify(ca.DM(A))
    return A, ca.reshape(ca.mtimes(A, w if w_mx is None else w_mx), nz, n_pts)


def _block_diagonal(Fm: ca.MX, nz: int) -> ca.MX:
    """The horizontally stacked per-point blocks (r, nz n_pts) as one block diagonal."""
    return ca.diagcat(*ca.horzsplit(Fm, nz))


def lifted_derivatives(
    nlp: dict[str, ca.MX],
    g_other: ca.MX,
    chain: ChainPointFunctions,
    Zp: ca.MX,
    y_block: Block,
    y_scale: np.ndarray,
) -> dict[str, ca.Function]:
    """jac_g and hess_lag for nlpsol. g_other: the constraints before the lifted block
    (the rows of g after them are Y - P(Zp) / y_scale, Y: ``y_block`` of w); Zp: P's
    inputs at the points, linear in w (the chain states, and the design parameters)."""
    w, g = nlp["x"], nlp["g"]
    n_other = g_other.numel()
    nz, n_pts = Zp.shape
    p = ca.MX.sym("p", 0)
    A, Zw = point_inputs(w, Zp)
    inv_ys = ca.DM(np.tile(1.0 / y_scale, n_pts))
    nw, m = w.numel(), chain.m
    rows = list(range(m * n_pts))
    cols = list(range(y_block.start, y_block.start + m * n_pts))
    S_Y = ca.DM(ca.Sparsity.triplet(m * n_pts, nw, rows, cols), 1.0)  # d(vec Y)/dw
    BJ = _block_diagonal(chain.JP.map(n_pts)(Zw), nz)
    J_lift = S_Y - ca.mtimes(ca.diag(inv_ys), ca.mtimes(BJ, A))
    J_other = ca.jacobian(g_other, w)
    jac_g = ca.Function("nlp_jac_g", [w, p], [g, ca.vertcat(J_other, J_lift)],
                        ["x", "p"], ["g", "jac_g_x"])  # fmt: skip

    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", g.numel())
    L = lam_f * nlp["f"] + ca.dot(lam_g[:n_other], g_other)
    H_other = ca.hessian(L, w)[0]
    mu = -ca.reshape(lam_g[n_other:], m, n_pts) * ca.repmat(ca.DM(1.0 / y_scale), 1, n_pts)
    Q0 = ca.DM.zeros(m, m * n_pts)
    BH = _block_diagonal(chain.HP.map(n_pts)(Zw, mu, Q0), nz)
    H = H_other + ca.mtimes(A.T, ca.mtimes(BH, A))
    hess = ca.Function("nlp_hess_l", [w, p, lam_f, lam_g], [ca.triu(H)],
                       ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])  # fmt: skip
    return {"jac_g": jac_g, "hess_lag": hess}


def inline_derivatives(
    w: ca.SX,
    Ys: ca.SX,
    f: Any,
    g: Any,
    chain: ChainPointFunctions,
    Zp: Any,
    y_scale: np.ndarray,
    w_mx: ca.MX,
) -> dict[str, ca.Function]:
    """grad_f, jac_g and hess_lag (Functions of w_mx) for nlpsol of min f(w, Y(w)) s.t.
    g(w, Y(w)), Y(w) = P(Zp) / y_scale (module docstring). w, Ys (m, n_pts): the SX
    symbols of f and g (simple expressions: their derivatives are SX, cheap to
    evaluate); Zp (nz, n_pts): P's inputs, linear in w. When d2L/dY2 couples the outputs
    of one point only (every shipped objective), T' L_YY T is formed inside the per-point
    Hessian (HP's Q), without the per-point Jacobians; the gradient uses P's reverse
    sweep (VJP)."""
    nz, n_pts = Zp.shape
    m = chain.m
    p = ca.MX.sym("p", 0)
    A, Zw = point_inputs(w, Zp, w_mx)
    inv_ys = ca.repmat(ca.DM(1.0 / y_scale), 1, n_pts)
    Yw = chain.P.map(n_pts)(Zw) * inv_ys  # Y(w) (m, n_pts), MX
    y = ca.vec(Ys)

    def at_y(name: str, exprs: list[ca.SX], *extra: ca.SX) -> tuple[list[ca.MX], list[ca.MX]]:
        """(exprs of (w, Ys, extra...) (SX) as MX of w_mx with Ys := Y(w), the MX
        symbols standing for extra)."""
        fn = ca.Function(name, [w, Ys, *extra], exprs)
        mx_extra = [ca.MX.sym(f"extra{i}", *e.shape) for i, e in enumerate(extra)]
        out = fn(w_mx, Yw, *mx_extra)
        return list(out) if isinstance(out, list | tuple) else [out], mx_extra

    (fv, gfw, gfy), _ = at_y("grad_parts", [f, ca.gradient(f, w), ca.gradient(f, y)])
    v = ca.reshape(gfy, m, n_pts) * inv_ys  # df/dP at every point
    grad = gfw + ca.mtimes(A.T, ca.vec(chain.VJP.map(n_pts)(Zw, v)))
    grad_f = ca.Function("nlp_grad_f", [w_mx, p], [fv, grad], ["x", "p"], ["f", "grad_f_x"])
    BJ = _block_diagonal(chain.JP.map(n_pts)(Zw), nz)
    T = ca.mtimes(ca.diag(ca.vec(inv_ys)), ca.mtimes(BJ, A))  # d vec(Y) / dw
    (gv, Jw, Jy), _ = at_y("jac_parts", [g, ca.jacobian(g, w), ca.jacobian(g, y)])
    jac_g = ca.Function("nlp_jac_g", [w_mx, p], [gv, Jw + ca.mtimes(Jy, T)],
                        ["x", "p"], ["g", "jac_g_x"])  # fmt: skip
    return {"grad_f": grad_f, "jac_g": jac_g, "hess_lag": _inline_hessian(
        w, Ys, f, g, chain, A, Zw, T, inv_ys, w_mx, at_y)}  # fmt: skip


def _inline_hessian(
    w: ca.SX,
    Ys: ca.SX,
    f: ca.SX,
    g: ca.SX,
    chain: ChainPointFunctions,
    A: ca.DM,
    Zw: ca.MX,
    T: ca.MX,
    inv_ys: ca.DM,
    w_mx: ca.MX,
    at_y: Any,
) -> ca.Function:
    """hess_lag of ``inline_derivatives`` (its docstring)."""
    nz, n_pts = Zw.shape
    m, nw = chain.m, w.numel()
    lam_f = ca.SX.sym("lam_f")
    lam_g = ca.SX.sym("lam_g", g.numel())
    y = ca.vec(Ys)
    L = lam_f * f + ca.dot(lam_g, g)
    Hz = ca.hessian(L, ca.vertcat(w, y))[0]
    Hww, HwY, HYY = Hz[:nw, :nw], Hz[:nw, nw:], Hz[nw:, nw:]
    rows, cols = HYY.sparsity().get_triplet()
    local = all(r // m == c // m for r, c in zip(rows, cols, strict=True))
    if local:  # per point: Q = D L_YY D (D = diag(1 / y_scale)), formed inside HP
        D = np.asarray(inv_ys[:, 0]).ravel()
        Qs = [HYY[i * m : (i + 1) * m, i * m : (i + 1) * m] for i in range(n_pts)]
        Q = ca.horzcat(*[ca.densify(ca.mtimes([ca.diag(D), q, ca.diag(D)])) for q in Qs])
    else:
        Q = ca.SX.zeros(m, m * n_pts)
    parts = [Hww, HwY, ca.gradient(L, y), Q] + ([] if local else [HYY])
    out, (lf, lg) = at_y("hess_parts", parts, lam_f, lam_g)
    Hww_, HwY_, L_y, Q_ = out[:4]
    mu = ca.reshape(L_y, m, n_pts) * inv_ys  # dL/dP at every point
    BH = _block_diagonal(chain.HP.map(n_pts)(Zw, mu, Q_), nz)
    H = Hww_ + ca.mtimes(A.T, ca.mtimes(BH, A))
    if HwY.nnz():  # e.g. a free duration's interval lengths times the forces
        cross = ca.mtimes(HwY_, T)
        H = H + cross + cross.T
    if not local:
        H = H + ca.mtimes(T.T, ca.mtimes(out[4], T))
    p = ca.MX.sym("p", 0)
    return ca.Function("nlp_hess_l", [w_mx, p, lf, lg], [ca.triu(H)],
                       ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])  # fmt: skip
