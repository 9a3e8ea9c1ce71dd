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

import casadi as ca
import numpy as np

from pmplan.planning.layout import Block
from pmplan.planning.points import ChainPointFunctions

__all__ = ["inline_derivatives", "lifted_derivatives", "point_inputs"]


def point_inputs(w: ca.MX, Zp: ca.MX) -> tuple[ca.DM, ca.MX]:
    """(A, Zw): the constant sparse A = d vec(Zp) / dw (Zp is linear in w) and
    Zp rebuilt as reshape(A w) (nz, n_pts), so that P's inputs are one product."""
    nz, n_pts = Zp.shape
    A = ca.Function("A", [w], [ca.jacobian(ca.vec(Zp), w)])(ca.DM.zeros(w.shape))
    A = ca.sparsify(ca.DM(A))
    return A, ca.reshape(ca.mtimes(A, w), nz, n_pts)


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
    BH = _block_diagonal(chain.HP.map(n_pts)(Zw, mu), nz)
    H = H_other + ca.mtimes(A.T, ca.mtimes(BH, A))
    hess = ca.Function("nlp_hess_l", [w, p, lam_f, lam_g], [ca.triu(H)],
                       ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])  # fmt: skip
    return {"jac_g": jac_g, "hess_lag": hess}


def inline_derivatives(
    w: ca.MX,
    Ys: ca.MX,
    f: ca.MX,
    g: ca.MX,
    chain: ChainPointFunctions,
    Zp: ca.MX,
    y_scale: np.ndarray,
) -> dict[str, ca.Function]:
    """grad_f, jac_g and hess_lag for nlpsol of min f(w, Y(w)) s.t. g(w, Y(w)), with
    Y(w) = P(Zp) / y_scale (module docstring). Ys (m, n_pts): the symbol standing for
    Y in f and g; Zp (nz, n_pts): P's inputs, linear in w."""
    nz, n_pts = Zp.shape
    m = chain.m
    p = ca.MX.sym("p", 0)
    A, Zw = point_inputs(w, Zp)
    inv_ys = ca.repmat(ca.DM(1.0 / y_scale), 1, n_pts)
    Yw = chain.P.map(n_pts)(Zw) * inv_ys  # Y(w) (m, n_pts)
    BJ = _block_diagonal(chain.JP.map(n_pts)(Zw), nz)
    T = ca.mtimes(ca.diag(ca.vec(inv_ys)), ca.mtimes(BJ, A))  # d vec(Y) / dw
    y = ca.vec(Ys)

    def at_y(name: str, exprs: list[ca.MX], *extra: ca.MX) -> list[ca.MX]:
        """exprs of (w, Ys, extra...) with Ys := Y(w)."""
        fn = ca.Function(name, [w, Ys, *extra], exprs)
        out = fn(w, Yw, *extra)
        return list(out) if isinstance(out, list | tuple) else [out]

    f_w, f_y = ca.gradient(f, w), ca.gradient(f, y)
    fv, gfw, gfy = at_y("grad_parts", [f, f_w, f_y])
    grad_f = ca.Function("nlp_grad_f", [w, p], [fv, gfw + ca.mtimes(T.T, gfy)],
                         ["x", "p"], ["f", "grad_f_x"])  # fmt: skip
    gv, Jw, Jy = at_y("jac_parts", [g, ca.jacobian(g, w), ca.jacobian(g, y)])
    jac_g = ca.Function("nlp_jac_g", [w, p], [gv, Jw + ca.mtimes(Jy, T)],
                        ["x", "p"], ["g", "jac_g_x"])  # fmt: skip

    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", g.numel())
    L = lam_f * f + ca.dot(lam_g, g)
    z = ca.vertcat(w, y)
    Hz = ca.hessian(L, z)[0]
    nw = w.numel()
    parts = [Hz[:nw, :nw], Hz[:nw, nw:], Hz[nw:, nw:], ca.gradient(L, y)]
    Hww, HwY, HYY, L_y = at_y("hess_parts", parts, lam_f, lam_g)
    mu = ca.reshape(L_y, m, n_pts) * inv_ys  # dL/dP at every point
    BH = _block_diagonal(chain.HP.map(n_pts)(Zw, mu), nz)
    cross = ca.mtimes(HwY, T)
    H = Hww + cross + cross.T + ca.mtimes(T.T, ca.mtimes(HYY, T)) + ca.mtimes(A.T, ca.mtimes(BH, A))
    hess = ca.Function("nlp_hess_l", [w, p, lam_f, lam_g], [ca.triu(H)],
                       ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])  # fmt: skip
    return {"grad_f": grad_f, "jac_g": jac_g, "hess_lag": hess}
