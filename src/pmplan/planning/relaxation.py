"""Re-plans from a start state that no plan can leave within the limits: the start's
velocity and acceleration softened by an exact L1 penalty.

In a control loop the start of a re-plan is the measured state. It can be one from
which no motion keeps the limits: at the workspace box's bound with an acceleration
pointing out of it (with the velocity v >= 0 into the box, the motion under the largest
inward jerk j stays in the box only if v >= 3 a^2 / (8 j)), and IPOPT then proves the
re-plan infeasible. The relaxed NLP keeps the measured pose eta fixed and lets the
start's eta_d and eta_dd (the NLP's scaled chain state X[n:3n, 0]) move, at the price

    rho * sum_i |x_i - x_start,i| / x_scale,i      (x_scale: the chain's scaling,
                                                   half the box over T_ref^1, ^2)

written with slacks s+, s- >= 0: x - s+ + s- = x_start (rows appended to g), rho
(s+ + s-) added to the objective. It is an exact penalty: when the re-plan is feasible
and rho exceeds the largest multiplier of the fixed start components (in the
normalized objective), the relaxed NLP has the same optimum with s = 0; when it is
not, the plan starts from the nearest start (in that weighted L1 norm, traded against
the objective at rate rho) from which the limits hold. The derivatives IPOPT is given
are the NLP's own, extended by the (linear) slack rows and columns.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from pmplan.planning import guess as gs
from pmplan.planning.chain import CHAIN
from pmplan.planning.transcription import CollocationNLP

__all__ = ["DEFAULT_PENALTY", "RelaxedNLP", "relaxed_nlp", "slack_changes"]

#: rho, the L1 weight in the normalized objective (which is about 1 on the guess): a
#: hundred times the largest start-state multiplier measured on the shipped
#: paper_min_force_jerk_limited re-plans (test_replan checks rho against it)
DEFAULT_PENALTY = 1e3


@dataclass(frozen=True)
class RelaxedNLP:
    """The relaxed NLP of a built CollocationNLP: nlp (nlpsol's x, f, g) in z = (w, s+,
    s-); derivatives: nlpsol's grad_f / jac_g / hess_lag of it; index: the positions in w
    of the softened start components (eta_d, eta_dd: X[n:3n, 0]); n_w, n_g: the base
    NLP's sizes; penalty: rho."""

    nlp: dict[str, ca.MX]
    derivatives: dict[str, ca.Function]
    index: np.ndarray
    n_w: int
    n_g: int
    penalty: float

    @property
    def k(self) -> int:
        """The number of softened components."""
        return int(self.index.size)

    def bounds(self, nlp: CollocationNLP) -> dict[str, np.ndarray]:
        """lbx, ubx, lbg, ubg of z for the bounds of ``nlp`` (the built NLP seen as one
        problem: its start state is the slack rows' right-hand side; the softened
        components get the state bounds of the later points)."""
        sc, problem = nlp.scales, nlp.problem
        lo, hi = gs.state_bounds(problem)
        x_start, _ = gs.boundary_states(problem)
        rows = self._rows(nlp)
        lbx, ubx = nlp.lbx.copy(), nlp.ubx.copy()
        lbx[self.index], ubx[self.index] = lo[rows] / sc.x[rows], hi[rows] / sc.x[rows]
        target = x_start[rows] / sc.x[rows]
        zeros, inf = np.zeros(2 * self.k), np.full(2 * self.k, np.inf)
        return dict(lbx=np.concatenate([lbx, zeros]), ubx=np.concatenate([ubx, inf]),
                    lbg=np.concatenate([nlp.lbg, target]),
                    ubg=np.concatenate([nlp.ubg, target]))  # fmt: skip

    def _rows(self, nlp: CollocationNLP) -> np.ndarray:
        """The chain-state rows (n..3n) of the softened components."""
        return self.index - nlp.layout["X"].start

    def start_point(
        self, w0: np.ndarray, lam_x0: np.ndarray | None, lam_g0: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """(z0, lam_x0, lam_g0) of z from the base NLP's (w0: s = 0; the multipliers of
        the fixed start components become those of the slack rows, and the slacks' bound
        multipliers follow from stationarity: rho -/+ lam + lam_s = 0)."""
        z0 = np.concatenate([w0, np.zeros(2 * self.k)])
        if lam_x0 is None or lam_g0 is None:
            return z0, None, None
        lam = np.clip(lam_x0[self.index], -self.penalty, self.penalty)
        lx = lam_x0.copy()
        lx[self.index] = 0.0
        lam_s = np.concatenate([lam - self.penalty, -lam - self.penalty])
        return z0, np.concatenate([lx, lam_s]), np.concatenate([lam_g0, lam])

    def split(
        self, z: np.ndarray, lam_x: np.ndarray, lam_g: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(w, lam_x, lam_g, s) of the base NLP from z's solution: the slack rows'
        multipliers become the start components' bound multipliers (as if fixed), s the
        slacks (2k,): s+, then s- (scaled)."""
        w = z[: self.n_w].copy()
        lx = lam_x[: self.n_w].copy()
        lx[self.index] = lam_g[self.n_g :]
        return w, lx, lam_g[: self.n_g].copy(), z[self.n_w :].copy()


def relaxed_nlp(nlp: CollocationNLP, penalty: float = DEFAULT_PENALTY) -> RelaxedNLP:
    """The relaxed NLP (module docstring) of a built NLP without a path (its chain state
    is eta's: the softened components are eta_d, eta_dd at the start)."""
    if nlp.problem.path is not None:
        raise ValueError("the start relaxation needs a problem without a path")
    n = nlp.n_chain
    index = nlp.layout["X"].start + np.arange(n, CHAIN * n)
    k, n_w, n_g = index.size, nlp.n_variables, nlp.n_constraints
    w = nlp.nlp["x"]
    base = ca.Function("base", [w], [nlp.nlp["f"], nlp.nlp["g"]])
    z = ca.MX.sym("z", n_w + 2 * k)
    wz, sp, sm = z[:n_w], z[n_w : n_w + k], z[n_w + k :]
    f0, g0 = base(wz)
    E = ca.DM(ca.Sparsity.triplet(k, n_w, list(range(k)), [int(i) for i in index]), 1.0)
    I_k = ca.DM.eye(k)
    f = f0 + penalty * ca.sum1(sp) + penalty * ca.sum1(sm)
    g = ca.vertcat(g0, ca.mtimes(E, wz) - sp + sm)
    derivatives = _derivatives(nlp.derivatives, z, wz, n_w, n_g, k, E, I_k, penalty, f, g)
    return RelaxedNLP({"x": z, "f": f, "g": g}, derivatives, index, n_w, n_g, float(penalty))


def _derivatives(
    base: dict[str, ca.Function],
    z: ca.MX,
    wz: ca.MX,
    n_w: int,
    n_g: int,
    k: int,
    E: ca.DM,
    I_k: ca.DM,
    penalty: float,
    f: ca.MX,
    g: ca.MX,
) -> dict[str, ca.Function]:
    """The base NLP's grad_f, jac_g, hess_lag (those it has) extended to z: the slacks
    enter f and g linearly, so they add a constant gradient, constant Jacobian rows and
    columns, and nothing to the Hessian."""
    p = ca.MX.sym("p", 0)
    out: dict[str, ca.Function] = {}
    if "grad_f" in base:
        fv, gw = base["grad_f"](wz, p)
        grad = ca.vertcat(gw, ca.DM.ones(2 * k) * penalty)
        out["grad_f"] = ca.Function("nlp_grad_f", [z, p], [f, grad], ["x", "p"],
                                    ["f", "grad_f_x"])  # fmt: skip
    if "jac_g" in base:
        _, Jw = base["jac_g"](wz, p)
        J = ca.vertcat(ca.horzcat(Jw, ca.MX(n_g, 2 * k)), ca.horzcat(E, -I_k, I_k))
        out["jac_g"] = ca.Function("nlp_jac_g", [z, p], [g, J], ["x", "p"], ["g", "jac_g_x"])
    if "hess_lag" in base:
        lam_f = ca.MX.sym("lam_f")
        lam_g = ca.MX.sym("lam_g", n_g + k)
        Hw = base["hess_lag"](wz, p, lam_f, lam_g[:n_g])
        H = ca.diagcat(Hw, ca.MX(2 * k, 2 * k))
        out["hess_lag"] = ca.Function("nlp_hess_l", [z, p, lam_f, lam_g], [H],
                                      ["x", "p", "lam_f", "lam_g"],
                                      ["triu_hess_gamma_x_x"])  # fmt: skip
    return out


def slack_changes(rel: RelaxedNLP, nlp: CollocationNLP, s: np.ndarray) -> np.ndarray:
    """The planned minus the given start components (k,) [SI] from the slacks s (2k,)
    (x = x_start + s+ - s-, scaled)."""
    rows = rel._rows(nlp)
    return (s[: rel.k] - s[rel.k :]) * nlp.scales.x[rows]
