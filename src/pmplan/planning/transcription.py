"""Direct collocation of a ``Problem`` into an NLP (no solve: ``nlp.solve()`` does).

``build(problem)`` returns a ``CollocationNLP`` that can be inspected (sizes, bounds,
initial guess, the named blocks of the decision and constraint vectors) before
``nlp.solve()``.

Transcription: the state is an integrator chain of width n: x = (p, p_d, p_dd)
with the jerk p_ddd as the control, piecewise constant on N intervals of length
h = T / N (a free T: N equal lengths tied by equalities). Without a path, p = eta
(n: the mechanism's eta size); with a path, p = s (n = 1) and eta = path(s), eta_d = path'(s) s_d,
eta_dd = path'(s) s_dd + path''(s) s_d^2. The dynamics are collocated
(``pmplan.planning.collocation``). The model's point function P (forces, q, q_d,
margins: ``pmplan.planning.points``) gives the outputs Y at every distinct point; limits
(``constraints``) and objective (``objective``) are written simple in (X, Y). By
default Y is inline, Y = P(x) in the constraints and objective (the smallest KKT
system); with ``lifted = true`` Y is a block of variables with Y = P(x) as equalities.
Either way IPOPT's derivatives are assembled from CasADi's derivatives in (X, Y) and
P's compiled per-point Jacobian and Hessian (``derivatives``). Variables, constraints
and objective are scaled;
every block of the decision vector is named (``layout``; ``guess`` writes bounds and
the initial guess by name).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from pmplan.planning import guess as gs
from pmplan.planning.backends import SolverBackend, get_backend
from pmplan.planning.chain import CHAIN, eta_size
from pmplan.planning.collocation import PointGrid, add_dynamics, collocation_coefficients
from pmplan.planning.collocation import lagrange_matrix as lagrange_matrix
from pmplan.planning.constraints import add_limits
from pmplan.planning.derivatives import inline_derivatives, lifted_derivatives
from pmplan.planning.layout import Constraints, Layout
from pmplan.planning.limits import LIMITS
from pmplan.planning.objective import (
    TermContext,
    epigraph_blocks,
    fixed_refs,
    needs_deformation,
    normalized_objective,
    objective_terms,
)
from pmplan.planning.points import (
    ChainPointFunctions,
    chain_point_functions,
    chain_to_eta,
    design_point_function,
    force_ref,
    output_scales,
    point_function,
    quintic_outputs,
    reference_duration,
    second_order_point,
    start_state,
)
from pmplan.planning.problem import Problem
from pmplan.planning.progress import ProgressCallback
from pmplan.planning.solver import RawSolution

__all__ = ["CollocationNLP", "RawSolution", "build", "lagrange_matrix", "make_layout"]


@dataclass
class CollocationNLP:
    """A built NLP: inspect ``n_variables``, ``n_constraints``, ``x0`` before ``solve``.

    layout / constraints: the named blocks of w and g (``pmplan.planning.layout``);
    grid: the points where the model is evaluated; scales: of the blocks' entries."""

    problem: Problem
    nlp: dict[str, ca.MX]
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
    layout: Layout
    constraints: Layout
    grid: PointGrid
    scales: gs.Scales
    chain: ChainPointFunctions
    derivatives: dict[str, ca.Function]  # nlpsol's jac_g and hess_lag

    @property
    def bounds(self) -> dict[str, np.ndarray]:
        """nlpsol's bounds: lbx, ubx (n_variables,), lbg, ubg (n_constraints,)."""
        return dict(lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg)

    @property
    def n_variables(self) -> int:
        """Number of decision variables."""
        return int(self.x0.size)

    @property
    def n_constraints(self) -> int:
        """Number of constraints (equalities and inequalities)."""
        return int(self.lbg.size)

    @property
    def point_index(self) -> np.ndarray:
        """(N, d+1): column of each (interval, tau) among the points."""
        return self.grid.index

    @property
    def end_index(self) -> int:
        """Column of the final state among the points."""
        return self.grid.end_index

    @property
    def backend(self) -> SolverBackend:
        """The solver backend of the problem's ``transcription.solver``."""
        return get_backend(self.problem.transcription.solver)

    def solve(
        self,
        verbose: bool = False,
        x0: np.ndarray | None = None,
        lam_x0: np.ndarray | None = None,
        lam_g0: np.ndarray | None = None,
        progress: ProgressCallback | None = None,
    ) -> RawSolution:
        """Run the solver from x0 (default: the built guess), with the multipliers
        lam_x0, lam_g0 when both are given (a warm start). verbose: print the solver's
        log; progress: called with an IterationInfo after every iteration
        (pmplan.planning.progress; by IPOPT, the condensed SQP and sqpmethod, not fatrop).
        The run is the backend's (``pmplan.planning.backends``)."""
        start = self.x0 if x0 is None else np.clip(x0, self.lbx, self.ubx)
        out = self.backend.solve(self, verbose, start, lam_x0, lam_g0, progress)
        return self.raw_solution(out.x, out.stats, out.f, out.elapsed, out.lam_x, out.lam_g)

    def raw_solution(
        self,
        w: np.ndarray,
        stats: dict[str, Any],
        f: float,
        elapsed: float,
        lam_x: np.ndarray,
        lam_g: np.ndarray,
    ) -> RawSolution:
        """The unscaled RawSolution of the (scaled) decision vector w."""
        parts = self.unpack(w)
        T, X, X_end, U = (np.asarray(v) for v in parts[:4])
        N = self.problem.transcription.intervals
        points = {
            self.unpack.name_out(4 + i): np.asarray(parts[4 + i])
            for i in range(self.unpack.n_out() - 4)
        }
        term_values = points.pop("terms").ravel()
        design = points.pop("design").ravel() if "design" in points else np.zeros(0)
        terms = {name: float(term_values[i]) for i, name in enumerate(self.term_refs)}
        return RawSolution(
            success=bool(stats.get("success", False)),
            status=str(stats.get("return_status", "unknown")),
            iterations=int(stats.get("iter_count", -1)),
            objective=f,
            T=float(T.ravel()[0]),
            X=gs.block_to_states(X, N),
            X_end=X_end.ravel(),
            U=U.reshape(self.n_chain, N, order="F"),
            points=points,
            terms=terms,
            solve_time=elapsed,
            stats={k: v for k, v in stats.items() if isinstance(v, int | float | str | bool)},
            w=np.asarray(w, float).copy(),
            lam_x=np.asarray(lam_x, float).copy(),
            lam_g=np.asarray(lam_g, float).copy(),
            signature=self.signature(),
            term_refs=dict(self.term_refs),
            design=design,
        )

    def signature(self) -> tuple[Any, ...]:
        """What must agree for a primal-dual warm start: the blocks of w and g (names,
        shapes) and the collocation scheme."""
        return (
            tuple((b.name, b.rows, b.cols) for b in self.layout),
            tuple((b.name, b.rows, b.cols) for b in self.constraints),
            self.problem.transcription.scheme,
        )


def make_layout(problem: Problem, nx: int, n: int, m: int, grid: PointGrid) -> Layout:
    """The blocks of the decision vector, in order (all scaled; see pmplan.planning.guess)."""
    N, d = problem.transcription.intervals, problem.transcription.degree
    lay = Layout()
    if problem.horizon.free:
        lay.add("H", N, 1, "interval lengths / (T_ref / N), tied equal")
    lay.add("X", nx, N * (d + 1), "chain states at (k, tau_j), column k (d+1) + j")
    lay.add("X_end", nx, 1, "the final chain state")
    lay.add("U", n, N, "the jerk on each interval")
    if problem.design is not None:
        lay.add("design", len(problem.design.keys), 1, "design parameters / p_scale ([design])")
    # fatrop: the epigraph variables as per-stage copies tied stage to stage
    copies = N + 1 if get_backend(problem.transcription.solver).stage_structured else 1
    for block, key in epigraph_blocks(problem.objective):
        lay.add(block, 1, copies, f"{key} / its scale (epigraph; per stage with fatrop)")
    if problem.transcription.lifted:
        lay.add("Y", m, grid.n_pts, "the model's outputs at the points / y_scale")
    return lay


def _setup(problem: Problem, extra: ca.Function | None) -> dict[str, Any]:
    """Coefficients, grid, point functions and scales of ``build``."""
    opt = problem.transcription
    tau, C, D, quad = collocation_coefficients(opt.degree, opt.scheme)
    n = eta_size(problem)
    wants_def = needs_deformation(problem.objective)
    if wants_def and extra is None:
        raise ValueError("deformation objectives need the deformation point function")
    design = problem.design
    if design is not None:
        pf = design_point_function(problem.robot, design.keys)
    else:
        pf = point_function(problem.robot, extra if wants_def else None)
    to_eta = chain_to_eta(problem, n)
    chain = chain_point_functions(pf, to_eta, CHAIN * n)
    midpoints = opt.check_midpoints and any(
        lim.midpoints and lim.is_set(problem.limits) for lim in LIMITS
    )
    grid = PointGrid.make(opt.intervals, tau, opt.scheme == "radau", midpoints)
    T_ref = reference_duration(problem)
    x_scale, u_scale = gs.chain_scales(problem, T_ref)
    dref, compat0 = 1.0, 1.0
    if wants_def and extra is not None:
        compat0 = float(extra(*start_state(problem))[1])
        dref = max(float(np.max(np.abs(quintic_outputs(problem, extra)))), 1e-9)
    p_scale = design.scale() if design is not None else np.zeros(0)
    sc = gs.Scales(x_scale, u_scale, output_scales(pf, problem, T_ref), T_ref,
                   force_ref(problem), dref, p_scale)  # fmt: skip
    return dict(tau=tau, C=C, D=D, quad=quad, n=n, to_eta=to_eta, chain=chain, grid=grid,
                sc=sc, compat0=compat0)  # fmt: skip


def build(
    problem: Problem,
    extra: ca.Function | None = None,
    term_refs: dict[str, float] | None = None,
) -> CollocationNLP:
    """Transcribe ``problem`` into a scaled NLP (no solve).

    extra: an optional point Function (eta, eta_d, eta_dd) -> (delta, ...) for the
    deformation objectives (its first output is used); term_refs: the objective terms'
    normalization (default: their values on the initial guess; a warm start passes the
    previous NLP's, so that its multipliers keep their scale).
    """
    t_start = time.perf_counter()
    s = _setup(problem, extra)
    N, n, grid, sc, chain = problem.transcription.intervals, s["n"], s["grid"], s["sc"], s["chain"]
    nx = CHAIN * n
    lay = make_layout(problem, nx, n, chain.m, grid)
    lifted = problem.transcription.lifted
    # inline: everything but the model is simple in (w, Y): SX, whose derivatives are
    # cheap to evaluate; the NLP itself is MX in w_mx (the model is a compiled call)
    sym: Any = ca.MX if lifted else ca.SX  # the expressions below are of this type
    w: Any = sym.sym("w", lay.size)
    w_mx: ca.MX = w if lifted else ca.MX.sym("w", lay.size)
    hk: Any = lay.view(w, "H") * (sc.T_ref / N) if "H" in lay else sym(np.full(N, sc.T_ref / N))
    T = ca.sum1(hk)
    Xb = ca.diag(ca.DM(sc.x)) @ lay.view(w, "X")
    d1 = len(s["tau"])
    X = [Xb[:, k * d1 : (k + 1) * d1] for k in range(N)]
    X_end = ca.DM(sc.x) * lay.view(w, "X_end")
    U = ca.diag(ca.DM(sc.u)) @ lay.view(w, "U")
    Xp = grid.states(X, X_end)
    E, Ed, Edd = s["to_eta"].map(grid.n_pts)(Xp)
    Ys: Any = lay.view(w, "Y") if lifted else ca.SX.sym("Ys", chain.m, grid.n_pts)
    Y = ca.repmat(ca.DM(sc.y), 1, grid.n_pts) * Ys
    p_si = ca.DM(sc.p) * lay.view(w, "design") if "design" in lay else sym.zeros(0)
    Zp = ca.vertcat(Xp, ca.repmat(p_si, 1, grid.n_pts)) if "design" in lay else Xp
    pts = {name: Y[sl, :] for name, sl in chain.slices.items()}

    cons = Constraints()
    Xsb = lay.view(w, "X")
    Xs = [Xsb[:, k * d1 : (k + 1) * d1] for k in range(N)]
    add_dynamics(cons, X, X_end, U, hk, s["C"], s["D"], sc.x, Xs, lay.view(w, "X_end"))
    add_limits(cons, problem, pts, E, Ed)
    qidx = [int(i) for i in grid.index[:, 1:].ravel()]
    epigraphs = {b: _per_point(lay, w, b, grid) for b, _ in epigraph_blocks(problem.objective)}
    ctx = TermContext(pts, ca.kron(hk, ca.DM(s["quad"])), qidx, T, epigraphs, sc.f_ref,
                      sc.dref, float(np.max(sc.x[:n])), s["compat0"], U, hk,
                      gs.jerk_ref(problem, sc.T_ref))  # fmt: skip
    terms = objective_terms(problem, cons, ctx)
    if "H" in lay:
        H = lay.view(w, "H")
        cons.add("tied_lengths", H[1:] - H[:-1], 0.0, 0.0, "H_k+1 - H_k")
    for name, _ in epigraph_blocks(problem.objective):
        if lay[name].cols > 1:
            v = lay.view(w, name)
            cons.add(f"{name}_ties", v[:, 1:] - v[:, :-1], 0.0, 0.0, "copy_k+1 - copy_k")
    g_other = cons.g()
    backend = get_backend(problem.transcription.solver)
    exact = backend.compiled_derivatives  # else (fatrop): CasADi's AD throughout
    P = chain.P if exact else second_order_point(chain)
    Zp_mx = Zp if lifted else ca.Function("Zp", [w], [Zp])(w_mx)
    Yw = P.map(grid.n_pts)(Zp_mx) / ca.repmat(ca.DM(sc.y), 1, grid.n_pts)  # Y(w), scaled
    if lifted:
        cons.add("lifted", Ys - Yw, 0.0, 0.0, "Y - P(x) / y_scale")

    x0 = initial_guess(problem, lay, grid, chain, sc, s["tau"], n)
    lbx, ubx = gs.fill_bounds(lay, problem, sc)
    term_vec = ca.vertcat(*terms.values()) if terms else ca.MX.zeros(0)
    term_w = term_vec if lifted else ca.Function("terms_y", [w, Ys], [term_vec])(w_mx, Yw)
    values0 = np.asarray(ca.Function("terms", [w_mx], [term_w])(x0)).ravel()
    refs = {**fixed_refs(sc.f_ref, sc.dref), **(term_refs or {})}
    J, term_refs = normalized_objective(problem, terms, values0, refs)
    point_names = ["E", "Ed", "Edd", *pts]
    tail, tail_names = ([p_si], ["design"]) if "design" in lay else ([], [])
    outs = [T, Xb, X_end, U, E, Ed, Edd, *pts.values(), term_vec, *tail]
    g_all = cons.g()
    if lifted:
        derivatives = {} if not exact else lifted_derivatives(
            {"x": w, "f": J, "g": g_all}, g_other, chain, Zp, lay["Y"], sc.y)  # fmt: skip
    else:
        derivatives = {} if not exact else inline_derivatives(w, Ys, J, g_all, chain, Zp, sc.y,
                                                           w_mx)  # fmt: skip
        J, g_all, *outs = ca.Function("at_y", [w, Ys], [J, g_all, *outs])(w_mx, Yw)
    unpack = ca.Function("unpack", [w_mx], outs, ["w"],
                         ["T", "X", "X_end", "U", *point_names, "terms", *tail_names])  # fmt: skip
    nlp = {"x": w_mx, "f": J, "g": g_all}
    lbg, ubg = cons.bounds()
    out = CollocationNLP(
        problem=problem, nlp=nlp, x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, unpack=unpack,
        tau=s["tau"], n_chain=n, to_eta=s["to_eta"], term_refs=term_refs,
        build_time=time.perf_counter() - t_start, ipopt_options=dict(problem.transcription.ipopt),
        layout=lay, constraints=cons.layout, grid=grid, scales=sc, chain=chain,
        derivatives=derivatives,
    )  # fmt: skip
    backend.after_build(out)
    return out


def _per_point(lay: Layout, w: ca.MX, name: str, grid: PointGrid) -> ca.MX:
    """Block ``name`` (1, 1 or N+1 stage copies) at every point (1, n_pts)."""
    v = lay.view(w, name)
    if lay[name].cols == 1:
        return ca.repmat(v, 1, grid.n_pts)
    return v[:, [int(k) for k in grid.stage_of_points()]]


def initial_guess(
    problem: Problem,
    lay: Layout,
    grid: PointGrid,
    chain: ChainPointFunctions,
    sc: gs.Scales,
    tau: np.ndarray,
    n: int,
) -> np.ndarray:
    """x0 (size,): H = 1, the chain guess (``guess.chain_guess``) over T_ref (within
    the state bounds), the design's start values, and the dependent blocks
    (``guess.complete_guess``)."""
    x0 = lay.vector()
    if "H" in lay:
        lay.put(x0, "H", 1.0)
    X, U = gs.chain_guess(problem, sc.T_ref, tau, n)
    lo, hi = gs.state_bounds(problem)  # clip: the end state is reached up to rounding
    X = np.clip(X, lo[:, None, None], hi[:, None, None])
    lay.put(x0, "X", gs.states_to_block(X) / sc.x[:, None])
    _, x_final = gs.boundary_states(problem)
    lay.put(x0, "X_end", (x_final / sc.x)[:, None])
    lay.put(x0, "U", U / sc.u[:, None])
    if problem.design is not None:
        lay.put(x0, "design", (problem.design.start(problem.robot) / sc.p)[:, None])
    gs.complete_guess(lay, x0, grid, chain, sc)
    return x0
