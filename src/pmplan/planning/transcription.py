"""Direct collocation of a ``Problem`` into an NLP, solved by IPOPT.

The only module that touches IPOPT. ``build(problem)`` returns a
``CollocationNLP`` that can be inspected (sizes, bounds, initial guess) before
``nlp.solve()``.

Transcription: the state is an integrator chain of width n: x = (p, p_d, p_dd)
with the jerk p_ddd as the control, piecewise constant on N intervals of length
h = T / N (a free T: N equal lengths tied by equalities). Without a path, p = eta
(n = 3); with a path, p = s (n = 1) and eta = path(s), eta_d = path'(s) s_d,
eta_dd = path'(s) s_dd + path''(s) s_d^2.
On each interval the state is the Lagrange polynomial through its values at
tau_0 = 0 and the d collocation points (Radau or Legendre), and

    sum_j C[j, r] X_j = h F(X_r, u)        r = 1..d     (collocation)
    X_next,0 = sum_j D_j X_j                            (continuity)

The model's point function P (forces, q, q_d, margins, from ``robot.fn``) is
lifted: its outputs at every distinct point are variables Y, with Y = P(x) as
equalities, so objective and limits are simple in (X, Y). IPOPT gets jac_g and
hess_lag assembled from CasADi's derivatives of those simple parts and from the
per-point Jacobian and Hessian of P, compiled once (``pmplan.planning.compiled``).
Integrals use the quadrature weights of the collocation points. Variables,
constraints and objective are scaled.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from pmplan.motion.trajectory import quintic
from pmplan.planning.compiled import compiled
from pmplan.planning.problem import Problem
from pmplan.planning.progress import ProgressCallback, iteration_callback_options
from pmplan.planning.solver_options import effective_ipopt_options

#: Smoothing of |f_i q_i_d| in the energy objective, relative to its scale.
ENERGY_SMOOTHING = 1e-3
#: Deformation objectives keep |compat_det| above this fraction of its start value.
COMPAT_MARGIN = 0.1


def collocation_coefficients(degree: int, scheme: str):
    """(tau (d+1,), C (d+1, d+1), D (d+1,), quad (d,)) for collocation on [0, 1].

    C[j, r] = L_j'(tau_r), D[j] = L_j(1) over the basis through all tau; quad: the
    quadrature weights of tau_1..tau_d (Gauss-Legendre or Gauss-Radau).
    """
    tau = np.append(0.0, ca.collocation_points(degree, scheme))
    d = degree
    C = np.zeros((d + 1, d + 1))
    D = np.zeros(d + 1)
    for j in range(d + 1):
        p = np.poly1d([1.0])
        for r in range(d + 1):
            if r != j:
                p *= np.poly1d([1.0, -tau[r]]) / (tau[j] - tau[r])
        D[j] = p(1.0)
        dp = np.polyder(p)
        C[j, :] = dp(tau)
    quad = np.zeros(d)
    for j in range(1, d + 1):
        p = np.poly1d([1.0])
        for r in range(1, d + 1):
            if r != j:
                p *= np.poly1d([1.0, -tau[r]]) / (tau[j] - tau[r])
        P = np.polyint(p)
        quad[j - 1] = P(1.0) - P(0.0)
    return tau, C, D, quad


def lagrange_matrix(tau: np.ndarray, s: np.ndarray) -> np.ndarray:
    """L (len(s), len(tau)): L[i, j] = L_j(s_i), the Lagrange basis through tau."""
    L = np.ones((len(s), len(tau)))
    for j in range(len(tau)):
        for r in range(len(tau)):
            if r != j:
                L[:, j] *= (s - tau[r]) / (tau[j] - tau[r])
    return L


def point_function(robot, extra: ca.Function | None = None) -> ca.Function:
    """The model at one point: (eta, eta_d, eta_dd) -> f (3,) [N], q (3,) [m],
    q_d (3,) [m/s], reach_margin (3,) [-], det_n [-] (det J_q diag(1, 1/l3, 1/l3)),
    and extra's outputs (e.g. the deformation) when given."""
    e = ca.SX.sym("eta", 3)
    ed = ca.SX.sym("eta_d", 3)
    edd = ca.SX.sym("eta_dd", 3)
    fn = robot.fn
    f = fn.inverse_dynamics(e, ed, edd)
    ik = fn.ik(eta=e)
    J_q = fn.maps(e, ed)[1]
    l3 = robot.params.geometry.l3
    outs = [f, ik["q"], J_q @ ed, ik["reach_margin"], ik["det_Jq"] / l3**2]
    names = ["f", "q", "q_d", "reach_margin", "det_n"]
    if extra is not None:
        outs += extra(e, ed, edd) if extra.n_out() > 1 else [extra(e, ed, edd)]
        names += [extra.name_out(i) for i in range(extra.n_out())]
    # The calls are inlined (SX); cse merges what they share (the inverse kinematics).
    return ca.Function("model_point", [e, ed, edd], ca.cse(outs), ["eta", "eta_d", "eta_dd"], names)


@dataclass
class RawSolution:
    """What IPOPT returned, unscaled. X: (n_x, N, d+1) states; X_end (n_x,);
    U: (n_u, N) jerks; T [s]; points: the model's outputs at the NLP's points."""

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


@dataclass
class CollocationNLP:
    """A built NLP: inspect ``n_variables``, ``n_constraints``, ``x0`` before ``solve``."""

    problem: Problem
    nlp: dict
    x0: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    unpack: ca.Function
    tau: np.ndarray
    n_chain: int
    to_eta: ca.Function
    term_refs: dict[str, float]
    build_time: float
    ipopt_options: dict[str, Any]
    point_index: np.ndarray  # (N, d+1): column of each (interval, tau) among the points
    end_index: int  # column of the final state among the points
    derivatives: dict[str, ca.Function]  # nlpsol's jac_g and hess_lag

    @property
    def n_variables(self) -> int:
        """Number of decision variables."""
        return int(self.x0.size)

    @property
    def n_constraints(self) -> int:
        """Number of constraints (equalities and inequalities)."""
        return int(self.lbg.size)

    def solve(self, verbose: bool = False, progress: ProgressCallback | None = None) -> RawSolution:
        """Run IPOPT from x0. verbose: print IPOPT's log; progress: called with an
        IterationInfo after every iteration (pmplan.planning.progress)."""
        opts: dict[str, Any] = {"print_time": False, "calc_lam_p": False}
        opts.update(
            {
                f"ipopt.{k}": v
                for k, v in effective_ipopt_options(self.ipopt_options, verbose).items()
            }
        )
        opts.update(self.derivatives)
        if progress is not None:
            bounds = (self.lbx, self.ubx, self.lbg, self.ubg)
            opts.update(iteration_callback_options(progress, self.nlp, *bounds))
        solver = ca.nlpsol("pmplan_ocp", "ipopt", self.nlp, opts)
        t0 = time.perf_counter()
        sol = solver(x0=self.x0, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg)
        elapsed = time.perf_counter() - t0
        stats = solver.stats()
        parts = self.unpack(sol["x"])
        T, X, X_end, U = (np.asarray(v) for v in parts[:4])
        n = self.n_chain
        N = self.problem.transcription.intervals
        d = self.problem.transcription.degree
        points = {
            self.unpack.name_out(4 + i): np.asarray(parts[4 + i])
            for i in range(self.unpack.n_out() - 4)
        }
        term_values = points.pop("terms").ravel()
        terms = {name: float(term_values[i]) for i, name in enumerate(self.term_refs)}
        return RawSolution(
            success=bool(stats.get("success", False)),
            status=str(stats.get("return_status", "unknown")),
            iterations=int(stats.get("iter_count", -1)),
            objective=float(sol["f"]),
            T=float(T.ravel()[0]),
            X=X.reshape(3 * n, d + 1, N, order="F").transpose(0, 2, 1),
            X_end=X_end.ravel(),
            U=U.reshape(n, N, order="F"),
            points=points,
            terms=terms,
            solve_time=elapsed,
            stats={k: v for k, v in stats.items() if isinstance(v, int | float | str | bool)},
        )


def _chain_to_eta(problem: Problem, n: int) -> ca.Function:
    """(x (3n,)) -> (eta, eta_d, eta_dd): identity without a path, the path map with one."""
    x = ca.SX.sym("x", 3 * n)
    if problem.path is None:
        return ca.Function(
            "to_eta", [x], [x[0:3], x[3:6], x[6:9]], ["x"], ["eta", "eta_d", "eta_dd"]
        )
    s, s_d, s_dd = x[0], x[1], x[2]
    eta = problem.path.eta_sx(s)
    eta_s = ca.jacobian(eta, s)
    eta_ss = ca.jacobian(eta_s, s)
    return ca.Function(
        "to_eta",
        [x],
        [eta, eta_s * s_d, eta_s * s_dd + eta_ss * s_d**2],
        ["x"],
        ["eta", "eta_d", "eta_dd"],
    )


def _guess(problem: Problem, T: float, times: np.ndarray, n: int) -> np.ndarray:
    """Initial states (3n, len(times)): the quintic between the boundary states."""
    if problem.path is None:
        tr = quintic(times, problem.start.eta, problem.end.eta, T)
        return np.vstack([tr.eta.T, tr.eta_d.T, tr.eta_dd.T])
    tr = quintic(times, [0.0], [1.0], T)
    return np.vstack([tr.eta.T, tr.eta_d.T, tr.eta_dd.T])


@dataclass
class ChainPointFunctions:
    """The model at one point as a function of the chain state x (3n,):
    P: x -> y (m,), the point function's outputs stacked (rows by ``slices``);
    JP: x -> dy/dx (m, 3n); HP: (x, mu (m,)) -> d^2(mu . y)/dx^2 (3n, 3n)."""

    P: ca.Function
    JP: ca.Function
    HP: ca.Function
    m: int
    slices: dict[str, slice]


_CHAIN_CACHE: dict[tuple, ChainPointFunctions] = {}


def chain_point_functions(pf: ca.Function, to_eta: ca.Function, nx: int) -> ChainPointFunctions:
    """P, JP, HP of ``pf o to_eta``, compiled (pmplan.planning.compiled), cached per pair."""
    key = (pf.serialize(), to_eta.serialize(), bool(os.environ.get("PMPLAN_NO_COMPILE")))
    if key in _CHAIN_CACHE:
        return _CHAIN_CACHE[key]
    x = ca.SX.sym("x", nx)
    outs = pf(*to_eta(x))
    outs = outs if isinstance(outs, list | tuple) else [outs]
    slices, k = {}, 0
    for i, o in enumerate(outs):
        slices[pf.name_out(i)] = slice(k, k + o.numel())
        k += o.numel()
    y = ca.vertcat(*outs)
    mu = ca.SX.sym("mu", k)
    P = ca.Function("pm_point", [x], [ca.cse(y)])
    JP = ca.Function("pm_point_jac", [x], [ca.cse(ca.densify(ca.jacobian(y, x)))])
    HP = ca.Function(
        "pm_point_hess", [x, mu], [ca.cse(ca.densify(ca.hessian(ca.dot(mu, y), x)[0]))]
    )
    P, JP, HP = compiled([P, JP, HP], tag="pm_point")
    out = ChainPointFunctions(P, JP, HP, k, slices)
    _CHAIN_CACHE[key] = out
    return out


def _output_scales(pf: ca.Function, problem: Problem, T_ref: float) -> np.ndarray:
    """Scale of each stacked output of the point function (SI units of each row)."""
    l3 = problem.robot.params.geometry.l3
    per = {"f": _force_ref(problem), "q": l3, "q_d": l3 / T_ref}
    rows = []
    for i in range(pf.n_out()):
        rows += [per.get(pf.name_out(i), 1.0)] * pf.size1_out(i)
    return np.asarray(rows, float)


def _lifted_derivatives(nlp, g_other, chain, Xp, n_pts, y_scale) -> dict[str, ca.Function]:
    """jac_g and hess_lag for nlpsol: CasADi's derivatives of everything but the
    lifted equalities (g_other: the constraints before them), whose derivatives
    come from the compiled JP and HP."""
    w, g = nlp["x"], nlp["g"]
    n_other = g_other.numel()
    nx = Xp.shape[0]
    p = ca.MX.sym("p", 0)
    A = ca.Function("A", [w], [ca.jacobian(ca.vec(Xp), w)])(ca.DM.zeros(w.shape))  # const
    A = ca.sparsify(ca.DM(A))
    inv_ys = ca.DM(np.tile(1.0 / y_scale, n_pts))
    Xw = ca.reshape(ca.mtimes(A, w), nx, n_pts)
    # d(vec Y_s)/dw: the last m n_pts variables
    nw = w.numel()
    m = chain.m
    S_Y = ca.DM(ca.Sparsity.triplet(m * n_pts, nw, list(range(m * n_pts)),
                                    list(range(nw - m * n_pts, nw))), 1.0)  # fmt: skip
    JPm = chain.JP.map(n_pts)(Xw)  # (m, nx n_pts)
    BJ = ca.diagcat(*ca.horzsplit(JPm, nx))
    J_lift = S_Y - ca.mtimes(ca.diag(inv_ys), ca.mtimes(BJ, A))
    J_other = ca.jacobian(g_other, w)
    jac_g = ca.Function("nlp_jac_g", [w, p], [g, ca.vertcat(J_other, J_lift)],
                        ["x", "p"], ["g", "jac_g_x"])  # fmt: skip

    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", g.numel())
    L = lam_f * nlp["f"] + ca.dot(lam_g[:n_other], g_other)
    H_other = ca.hessian(L, w)[0]
    mu = -ca.reshape(lam_g[n_other:], m, n_pts) * ca.repmat(ca.DM(1.0 / y_scale), 1, n_pts)
    HPm = chain.HP.map(n_pts)(Xw, mu)  # (nx, nx n_pts)
    BH = ca.diagcat(*ca.horzsplit(HPm, nx))
    H = H_other + ca.mtimes(A.T, ca.mtimes(BH, A))
    hess = ca.Function("nlp_hess_l", [w, p, lam_f, lam_g], [ca.triu(H)],
                       ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])  # fmt: skip
    return {"jac_g": jac_g, "hess_lag": hess}


def build(problem: Problem, extra: ca.Function | None = None) -> CollocationNLP:
    """Transcribe ``problem`` into a scaled NLP (no solve).

    extra: an optional point Function (eta, eta_d, eta_dd) -> (delta, ...) for the
    deformation objectives (its first output is used).
    """
    t_start = time.perf_counter()
    opt = problem.transcription
    N, d = opt.intervals, opt.degree
    tau, C, D, quad = collocation_coefficients(d, opt.scheme)
    radau = opt.scheme == "radau"
    n = 1 if problem.path is not None else 3
    nx = 3 * n
    lim = problem.limits
    robot = problem.robot
    wants_def = any(problem.objective.get(k, 0) for k in ("deformation_l2", "deformation_peak"))
    if wants_def and extra is None:
        raise ValueError("deformation objectives need the deformation point function")
    pf = point_function(robot, extra if wants_def else None)
    to_eta = _chain_to_eta(problem, n)

    # ---- scales
    T_ref = problem.horizon.duration if not problem.horizon.free else problem.horizon.guess
    if problem.path is None:
        p_ref = np.maximum(0.5 * (lim.eta_upper - lim.eta_lower), 1e-3)
    else:
        p_ref = np.ones(1)
    x_scale = np.concatenate([p_ref, p_ref / T_ref, p_ref / T_ref**2])
    u_scale = p_ref / T_ref**3

    # ---- variables (scaled)
    # A free duration is N equal interval lengths tied by equalities: each collocation
    # block then depends on its own length only, which keeps the KKT system sparse.
    Hs = ca.MX.sym("H_s", N) if problem.horizon.free else None
    Xs = [ca.MX.sym(f"X{k}", nx, d + 1) for k in range(N)]
    Xe = ca.MX.sym("X_end", nx)
    Us = ca.MX.sym("U", n, N)
    peak = ca.MX.sym("peak") if problem.objective.get("force_peak", 0) else None
    dpeak = ca.MX.sym("dpeak") if problem.objective.get("deformation_peak", 0) else None
    hk = Hs * (T_ref / N) if Hs is not None else ca.MX(np.full(N, T_ref / N))  # [s]
    T = ca.sum1(hk)
    X = [ca.diag(ca.DM(x_scale)) @ Xk for Xk in Xs]
    X_end = ca.DM(x_scale) * Xe
    U = ca.diag(ca.DM(u_scale)) @ Us

    # ---- distinct points and their index per (interval, tau)
    # (Radau's tau_d = 1 is the next interval's tau_0, or the final state.)
    cols, idx = [], np.zeros((N, d + 1), dtype=int)
    for k in range(N):
        for j in range(d if radau else d + 1):
            idx[k, j] = len(cols)
            cols.append(X[k][:, j])
    end_index = len(cols)
    cols.append(X_end)
    if radau:
        idx[:-1, d] = idx[1:, 0]
        idx[-1, d] = end_index
    # Limits hold between the collocation points too: check them also halfway
    # between consecutive points (the state polynomial there is linear in X).
    if opt.check_midpoints and (lim.f_max is not None or lim.q_d_max is not None):
        mids = 0.5 * (tau[:-1] + tau[1:])
        Lm = lagrange_matrix(tau, mids)
        for k in range(N):
            for m in range(len(mids)):
                cols.append(X[k] @ ca.DM(Lm[m]))
    n_pts = len(cols)
    Xp = ca.horzcat(*cols)
    E, Ed, Edd = to_eta.map(n_pts)(Xp)

    # ---- the model at the points, lifted: Y = P(x) at every point is a variable with
    # the equality Y - P(Xp) = 0; everything else is simple in (X, Y), and the
    # derivatives of P come from compiled per-point Jacobian and Hessian Functions.
    chain = chain_point_functions(pf, to_eta, nx)
    m = chain.m
    y_scale = _output_scales(pf, problem, T_ref)
    Ys = ca.MX.sym("Y", m, n_pts)
    Y = ca.repmat(ca.DM(y_scale), 1, n_pts) * Ys
    pts = {name: Y[sl, :] for name, sl in chain.slices.items()}

    g, lbg, ubg = [], [], []

    def add(expr, lo, hi):
        """Append lo <= expr <= hi (lo, hi broadcast against expr's shape)."""
        g.append(ca.vec(expr))
        shape = (expr.shape[0], expr.shape[1])
        lbg.append(np.broadcast_to(np.asarray(lo, float), shape).ravel(order="F"))
        ubg.append(np.broadcast_to(np.asarray(hi, float), shape).ravel(order="F"))

    # ---- dynamics: collocation and continuity (scaled by the state scale)
    inv_x = ca.DM(1.0 / x_scale)
    for k in range(N):
        for r in range(1, d + 1):
            xp = sum(C[j, r] * X[k][:, j] for j in range(d + 1))
            xr = X[k][:, r]
            rhs = ca.vertcat(xr[n:], U[:, k])
            add(N * inv_x * (xp - hk[k] * rhs), 0.0, 0.0)
        x_end_k = sum(D[j] * X[k][:, j] for j in range(d + 1))
        nxt = X[k + 1][:, 0] if k < N - 1 else X_end
        add(inv_x * (x_end_k - nxt), 0.0, 0.0)

    # ---- path constraints at every point
    f = pts["f"]
    if lim.f_max is not None:
        fm = np.asarray(lim.f_max, float)[:, None]
        add(f / fm, -1.0, 1.0)
    if peak is not None:
        f_ref = _force_ref(problem)
        add(ca.vertcat(peak - f / f_ref, peak + f / f_ref), 0.0, np.inf)
    if lim.q_lower is not None or lim.q_upper is not None:
        lo = np.asarray(lim.q_lower if lim.q_lower is not None else [-np.inf] * 3)[:, None]
        hi = np.asarray(lim.q_upper if lim.q_upper is not None else [np.inf] * 3)[:, None]
        add(pts["q"], lo, hi)
    if lim.q_d_max is not None:
        qm = np.asarray(lim.q_d_max, float)[:, None]
        add(pts["q_d"] / qm, -1.0, 1.0)
    add(pts["reach_margin"], lim.reach_margin, np.inf)
    sign = np.sign(_det_sign(problem))
    add(sign * pts["det_n"], lim.singular_margin, np.inf)
    if problem.path is not None:
        add(E, lim.eta_lower[:, None], lim.eta_upper[:, None])
        if lim.eta_d_max is not None:
            add(Ed / lim.eta_d_max[:, None], -1.0, 1.0)

    # ---- objective terms (at the collocation points tau_1..tau_d)
    wq = ca.kron(hk, ca.DM(quad))  # quadrature weights [s] of the collocation points
    qidx = idx[:, 1:].ravel()
    Wf = ca.DM(problem.force_weights)
    fq = f[:, list(qidx)]
    terms: dict[str, ca.MX] = {}
    obj = problem.objective
    if obj.get("force_l2", 0):
        terms["force_l2"] = ca.dot(wq, ca.sum1(Wf * fq**2).T)
    if obj.get("energy", 0):
        qd = pts["q_d"][:, list(qidx)]
        p = fq * qd
        eps = ENERGY_SMOOTHING * _force_ref(problem) * float(np.max(x_scale[:n]))
        terms["energy"] = ca.dot(wq, ca.sum1(ca.sqrt(p**2 + eps**2)).T)
    if peak is not None:
        terms["force_peak"] = peak * _force_ref(problem)
    if obj.get("time", 0):
        terms["time"] = T
    dref = 1.0
    if wants_def:
        delta = pts["delta"]
        # Keep the compatibility conditions regular (see pmplan.analysis.reactions: the paper's
        # conditions are singular at some poses): |compat_det| >= COMPAT_MARGIN x start.
        cd0 = float(extra(*_start_state(problem))[1])
        add(np.sign(cd0) * pts["compat_det"], COMPAT_MARGIN * abs(cd0), np.inf)
        dref = max(float(np.max(np.abs(_guess_outputs(problem, extra)))), 1e-9)
        if obj.get("deformation_l2", 0):
            terms["deformation_l2"] = ca.dot(wq, ca.sum1(delta[:, list(qidx)] ** 2).T)
        if dpeak is not None:
            add(ca.vertcat(dpeak - delta / dref, dpeak + delta / dref), 0.0, np.inf)
            terms["deformation_peak"] = dpeak * dref

    # ---- decision vector, bounds, guess
    w_parts, lbx, ubx, x0 = [], [], [], []
    times_k = np.array([[(k + t) * T_ref / N for t in tau] for k in range(N)])
    guess = _guess(problem, T_ref, times_k.ravel(), n).reshape(nx, N, d + 1)
    if problem.path is None:
        lo_x = np.concatenate([lim.eta_lower, -_or_inf(lim.eta_d_max), [-np.inf] * 3])
        hi_x = np.concatenate([lim.eta_upper, _or_inf(lim.eta_d_max), [np.inf] * 3])
    else:
        lo_x = np.array([0.0, 0.0, -np.inf])
        hi_x = np.array([1.0, np.inf, np.inf])
    if Hs is not None:
        w_parts.append(Hs)
        lbx.append(np.full(N, problem.horizon.lower / T_ref))
        ubx.append(np.full(N, problem.horizon.upper / T_ref))
        x0.append(np.ones(N))
        add(Hs[1:] - Hs[:-1], 0.0, 0.0)
    x_start = problem.start.x if problem.path is None else np.array([0.0, 0.0, 0.0])
    x_final = problem.end.x if problem.path is None else np.array([1.0, 0.0, 0.0])
    for k in range(N):
        w_parts.append(ca.vec(Xs[k]))
        lo = np.tile((lo_x / x_scale)[:, None], (1, d + 1))
        hi = np.tile((hi_x / x_scale)[:, None], (1, d + 1))
        if k == 0:
            lo[:, 0] = hi[:, 0] = x_start / x_scale
        lbx.append(lo.ravel(order="F"))
        ubx.append(hi.ravel(order="F"))
        x0.append((guess[:, k, :] / x_scale[:, None]).ravel(order="F"))
    w_parts.append(Xe)
    lbx.append(x_final / x_scale)
    ubx.append(x_final / x_scale)
    x0.append(x_final / x_scale)
    w_parts.append(ca.vec(Us))
    u_max = np.full(n, np.inf)
    if lim.eta_ddd_max is not None and problem.path is None:
        u_max = np.asarray(lim.eta_ddd_max, float) / u_scale
    lbx.append(np.tile(-u_max, N))
    ubx.append(np.tile(u_max, N))
    u_guess = np.diff(guess[2 * n :, :, :][:, :, [0, -1]], axis=2)[:, :, 0] / (T_ref / N)
    u_guess = np.clip(u_guess / u_scale[:, None], -u_max[:, None], u_max[:, None])
    x0.append(u_guess.ravel(order="F"))
    for extra_var in (peak, dpeak):
        if extra_var is not None:
            w_parts.append(extra_var)
            lbx.append([0.0])
            ubx.append([np.inf])
            x0.append([1.0])
    w_parts.append(ca.vec(Ys))
    Xp_fn = ca.Function("Xp", [ca.vertcat(*w_parts[:-1])], [Xp])
    Xp0 = np.asarray(Xp_fn(np.concatenate([np.ravel(v) for v in x0]))).reshape(nx, n_pts)
    Y0 = np.asarray(chain.P.map(n_pts)(Xp0)) / y_scale[:, None]
    lbx.append(np.full(m * n_pts, -np.inf))
    ubx.append(np.full(m * n_pts, np.inf))
    x0.append(Y0.ravel(order="F"))
    w = ca.vertcat(*w_parts)
    g_other = ca.vertcat(*g)
    g.append(ca.vec(Ys - chain.P.map(n_pts)(Xp) / ca.repmat(ca.DM(y_scale), 1, n_pts)))
    lbg.append(np.zeros(m * n_pts))
    ubg.append(np.zeros(m * n_pts))

    # ---- objective: each term divided by its value on the initial guess
    term_vec = ca.vertcat(*terms.values()) if terms else ca.MX.zeros(0)
    eval_terms = ca.Function("terms", [w], [term_vec])
    x0v = np.concatenate([np.ravel(v) for v in x0])
    refs = np.asarray(eval_terms(x0v)).ravel() if terms else np.zeros(0)
    term_refs = {}
    J = 0
    fixed_refs = {"force_peak": _force_ref(problem), "deformation_peak": dref}
    for i, name in enumerate(terms):
        ref = fixed_refs.get(name, refs[i])
        ref = float(ref) if np.isfinite(ref) and ref > 0 else 1.0
        term_refs[name] = ref
        J = J + obj[name] * terms[name] / ref
    if peak is not None:  # start the peak at the guess's peak force
        peak0 = np.max(np.abs(_guess_outputs(problem, None)))
        x0v[-1 if dpeak is None else -2] = peak0 / _force_ref(problem)

    point_names = ["E", "Ed", "Edd"] + list(pts)
    unpack = ca.Function(
        "unpack",
        [w],
        [T, ca.horzcat(*X), X_end, U, E, Ed, Edd, *pts.values(), term_vec],
        ["w"],
        ["T", "X", "X_end", "U", *point_names, "terms"],
    )
    nlp = {"x": w, "f": J, "g": ca.vertcat(*g)}
    derivatives = _lifted_derivatives(nlp, g_other, chain, Xp, n_pts, y_scale)
    build_time = time.perf_counter() - t_start
    nlp_obj = CollocationNLP(
        problem=problem,
        nlp=nlp,
        x0=x0v,
        lbx=np.concatenate([np.ravel(v) for v in lbx]).astype(float),
        ubx=np.concatenate([np.ravel(v) for v in ubx]).astype(float),
        lbg=np.concatenate(lbg).astype(float),
        ubg=np.concatenate(ubg).astype(float),
        unpack=unpack,
        tau=tau,
        n_chain=n,
        to_eta=to_eta,
        term_refs=term_refs,
        build_time=build_time,
        ipopt_options=dict(opt.ipopt),
        point_index=idx,
        end_index=end_index,
        derivatives=derivatives,
    )
    return nlp_obj


def _or_inf(v) -> np.ndarray:
    return np.full(3, np.inf) if v is None else np.asarray(v, float)


def _start_state(problem: Problem):
    """(eta, eta_d, eta_dd) at the start, (3,) each."""
    if problem.path is None:
        return problem.start.eta, problem.start.eta_d, problem.start.eta_dd
    return problem.path.eta(np.array([0.0]))[0], np.zeros(3), np.zeros(3)


def _guess_outputs(problem: Problem, fn: ca.Function | None) -> np.ndarray:
    """fn's first output (n, k) on the quintic guess; the forces (n, 3) [N] if fn is None."""
    T = problem.horizon.duration if not problem.horizon.free else problem.horizon.guess
    if problem.path is None:
        tr = quintic(np.linspace(0, T, 101), problem.start.eta, problem.end.eta, T)
        eta, eta_d, eta_dd = tr.eta, tr.eta_d, tr.eta_dd
    else:
        tr = quintic(np.linspace(0, T, 101), [0.0], [1.0], T)
        s, sd, sdd = tr.eta[:, 0], tr.eta_d[:, 0], tr.eta_dd[:, 0]
        eta, es, ess = problem.path.eta(s), problem.path.eta_s(s), problem.path.eta_ss(s)
        eta_d = es * sd[:, None]
        eta_dd = es * sdd[:, None] + ess * (sd**2)[:, None]
    if fn is None:
        return problem.robot.actuation_forces(eta, eta_d, eta_dd)
    return np.asarray(fn(eta.T, eta_d.T, eta_dd.T)[0]).T


def _force_ref(problem: Problem) -> float:
    """A force scale [N]: the static force at the start pose, at least 1 N."""
    f = problem.robot.static_forces(_start_state(problem)[0])
    return max(float(np.max(np.abs(f))), 1.0)


def _det_sign(problem: Problem) -> float:
    """det(J_q) at the start pose: the sign kept along the trajectory."""
    return float(problem.robot.inverse_kinematics(_start_state(problem)[0]).det_Jq)
