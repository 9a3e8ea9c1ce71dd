"""Scales, bounds and the initial guess of the NLP, written block by block by name.

Blocks of the decision vector (see ``transcription.make_layout``), all scaled:
H (N, 1) interval lengths / (T_ref / N) (free duration only); X (3n, N (d+1)) the
chain states at (interval k, tau_j) in column k (d+1) + j, over x_scale; X_end (3n, 1);
U (n, N) jerks over u_scale; peak, dpeak (1, 1) epigraph variables; Y (m, n_pts) the
model's outputs at the points over y_scale.

The default guess (``chain_guess``) is the motion with piecewise-constant jerk closest
to the quintic between the boundary states (least squares in the jerk) that reaches the
end state exactly: the chain is then integrated exactly, so every equality of the NLP
(collocation, continuity, tied lengths, lifted outputs) holds at the guess.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pmplan.motion.trajectory import quintic
from pmplan.planning.chain import CHAIN
from pmplan.planning.collocation import PointGrid
from pmplan.planning.layout import Layout
from pmplan.planning.limits import LIMITS
from pmplan.planning.points import ChainPointFunctions
from pmplan.planning.problem import Problem


@dataclass(frozen=True)
class Scales:
    """x (3n,) chain state [SI]; u (n,) jerk; y (m,) model outputs; T_ref [s] the
    reference duration; f_ref [N] the force scale; dref [-] the deformation scale;
    p (k,) the design parameters' [SI] (empty without [design])."""

    x: np.ndarray
    u: np.ndarray
    y: np.ndarray
    T_ref: float
    f_ref: float
    dref: float
    p: np.ndarray = field(default_factory=lambda: np.zeros(0))


def chain_scales(problem: Problem, T_ref: float) -> tuple[np.ndarray, np.ndarray]:
    """(x_scale (3n,), u_scale (n,)): half the workspace box (or 1 for the path
    parameter s) over T_ref^0..3."""
    lim = problem.limits
    if problem.path is None:
        p_ref = np.maximum(0.5 * (lim.eta_upper - lim.eta_lower), 1e-3)
    else:
        p_ref = np.ones(1)
    return np.concatenate([p_ref, p_ref / T_ref, p_ref / T_ref**2]), p_ref / T_ref**3


def jerk_ref(problem: Problem, T_ref: float) -> np.ndarray:
    """The jerk scale (n,) of the jerk_l2 term: the workspace box (or s's range 1)
    over T_ref^3 [m/s^3, rad/s^3]."""
    if problem.path is not None:
        return np.array([1.0 / T_ref**3])
    return (problem.limits.eta_upper - problem.limits.eta_lower) / T_ref**3


def boundary_states(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """(x_start, x_final) (3n,) [SI]: the boundary states, or s = 0 and 1 at rest."""
    if problem.path is None:
        return problem.start.x, problem.end.x
    return np.zeros(CHAIN), np.eye(CHAIN)[0]  # s = 0 and s = 1, at rest


def jerk_limit(problem: Problem, n: int) -> np.ndarray:
    """|u| bound (n,) [SI]: the tightest ``jerk_bound`` of the registered limits, or inf
    (and inf with a path: the control is then the path parameter's jerk)."""
    bound = np.full(n, np.inf)
    if problem.path is not None:
        return bound
    for lim in LIMITS:
        b = lim.jerk_bound(problem)
        if b is not None:
            bound = np.minimum(bound, b)
    return bound


def state_bounds(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) (3n,) [SI] of the chain state: the intersection of the registered
    limits' ``state_bounds`` (the box, |eta_d|; no path), or 0 <= s <= 1, s_d >= 0
    (path)."""
    if problem.path is not None:
        return np.array([0.0, 0.0, -np.inf]), np.array([1.0, np.inf, np.inf])
    size = CHAIN * problem.robot.mechanism.n
    lo, hi = np.full(size, -np.inf), np.full(size, np.inf)
    for lim in LIMITS:
        bounds = lim.state_bounds(problem)
        if bounds is not None:
            lo, hi = np.maximum(lo, bounds[0]), np.minimum(hi, bounds[1])
    return lo, hi


def fill_bounds(layout: Layout, problem: Problem, sc: Scales) -> tuple[np.ndarray, np.ndarray]:
    """(lbx, ubx) (size,): every block's bounds, scaled; the start and end states fixed."""
    lbx, ubx = layout.vector(-np.inf), layout.vector(np.inf)
    N = problem.transcription.intervals
    if "H" in layout:
        layout.put(lbx, "H", problem.horizon.lower / sc.T_ref)
        layout.put(ubx, "H", problem.horizon.upper / sc.T_ref)
    lo, hi = state_bounds(problem)
    x_start, x_final = boundary_states(problem)
    lo_X = np.tile((lo / sc.x)[:, None], (1, layout["X"].cols))
    hi_X = np.tile((hi / sc.x)[:, None], (1, layout["X"].cols))
    lo_X[:, 0] = hi_X[:, 0] = x_start / sc.x
    layout.put(lbx, "X", lo_X)
    layout.put(ubx, "X", hi_X)
    layout.put(lbx, "X_end", (x_final / sc.x)[:, None])
    layout.put(ubx, "X_end", (x_final / sc.x)[:, None])
    u_max = jerk_limit(problem, sc.u.size) / sc.u
    layout.put(lbx, "U", np.tile(-u_max[:, None], (1, N)))
    layout.put(ubx, "U", np.tile(u_max[:, None], (1, N)))
    for name in ("peak", "dpeak"):
        if name in layout:
            layout.put(lbx, name, 0.0)
    if problem.design is not None:
        layout.put(lbx, "design", (problem.design.lower / sc.p)[:, None])
        layout.put(ubx, "design", (problem.design.upper / sc.p)[:, None])
    return lbx, ubx


def states_to_block(X: np.ndarray) -> np.ndarray:
    """(nx, N, d+1) states -> the X block's layout (nx, N (d+1)), interval by interval."""
    nx, N, d1 = X.shape
    return X.transpose(0, 2, 1).reshape(nx, N * d1, order="F")


def block_to_states(B: np.ndarray, N: int) -> np.ndarray:
    """The inverse of ``states_to_block``: (nx, N (d+1)) -> (nx, N, d+1)."""
    nx = B.shape[0]
    return B.reshape(nx, -1, N, order="F").transpose(0, 2, 1)


def _chain_step(h: float) -> tuple[np.ndarray, np.ndarray]:
    """(A (3, 3), B (3,)): exact step of (p, p_d, p_dd) over h [s] with constant jerk."""
    A = np.array([[1.0, h, h**2 / 2], [0.0, 1.0, h], [0.0, 0.0, 1.0]])
    return A, np.array([h**3 / 6, h**2 / 2, h])


def chain_guess(
    problem: Problem, T: float, tau: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """(X (3n, N, d+1), U (n, N)) [SI]: the piecewise-constant-jerk motion over T [s]
    nearest to the quintic (least-squares change of the quintic's mean jerks) that
    reaches the end state exactly, sampled at (interval k, tau_j). The jerks are
    clipped to the jerk limit (then the end state may be missed)."""
    x_start, x_final = boundary_states(problem)
    N = problem.transcription.intervals
    return chain_motion(x_start, x_final, T, N, tau, jerk_limit(problem, n))


def chain_motion(
    x_start: np.ndarray,
    x_final: np.ndarray,
    T: float,
    N: int,
    tau: np.ndarray,
    u_max: np.ndarray,
    u_ref: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(X (3n, N, d+1), U (n, N)) [SI]: the piecewise-constant-jerk motion from x_start
    to x_final (3n,) over T [s] whose jerks are nearest (least squares) to u_ref (n, N)
    (default: the quintic's mean jerks between the positions) within |U| <= u_max (n,),
    integrated exactly from x_start. Jerks that reach the limit are held there and the
    rest take up the end-state miss (an active set); if none are left, the end state
    is missed."""
    n = x_start.size // CHAIN
    h = T / N
    if u_ref is None:
        acc = quintic(np.arange(N + 1) * h, x_start[:n], x_final[:n], T).eta_dd
        u_ref = (np.diff(acc, axis=0) / h).T  # (n, N) the quintic's mean jerk per interval
    A, B = _chain_step(h)
    G = np.column_stack([np.linalg.matrix_power(A, N - 1 - k) @ B for k in range(N)])  # (3, N)
    AN = np.linalg.matrix_power(A, N)
    U = np.zeros((n, N))
    X = np.zeros((CHAIN * n, N, len(tau)))
    s = tau * h
    for i in range(n):
        rows = [i, n + i, 2 * n + i]
        x = x_start[rows]
        U[i] = _nearest_jerks(G, x_final[rows] - AN @ x, np.asarray(u_ref[i], float), u_max[i])
        for k in range(N):
            p, v, a, j = x[0], x[1], x[2], U[i, k]
            X[rows[0], k] = p + v * s + a * s**2 / 2 + j * s**3 / 6
            X[rows[1], k] = v + a * s + j * s**2 / 2
            X[rows[2], k] = a + j * s
            x = A @ x + B * j
    return X, U


def _nearest_jerks(
    G: np.ndarray, target: np.ndarray, u_ref: np.ndarray, u_max: float
) -> np.ndarray:
    """u (N,) nearest to u_ref with G u = target (3,) and |u| <= u_max (active set)."""
    u = np.clip(u_ref, -u_max, u_max)
    free = np.ones(u.size, dtype=bool)
    for _ in range(u.size):
        miss = target - G @ u
        if not free.any() or np.max(np.abs(miss)) <= 1e-14 * (1.0 + np.max(np.abs(target))):
            break
        u[free] += np.linalg.lstsq(G[:, free], miss, rcond=None)[0]
        over = np.abs(u) > u_max
        if not over.any():
            break
        u = np.clip(u, -u_max, u_max)
        free &= ~over
    return u


def complete_guess(
    layout: Layout,
    x0: np.ndarray,
    grid: PointGrid,
    chain: ChainPointFunctions,
    sc: Scales,
) -> None:
    """Fill the dependent blocks of x0 from its X, X_end (and design): Y = P(x) / y_scale
    at the points (lifted outputs); peak = max |f| / f_ref and dpeak = max |delta| / dref
    over the points."""
    X = block_to_states(layout.get(x0, "X") * sc.x[:, None], grid.index.shape[0])
    X_end = layout.get(x0, "X_end").ravel() * sc.x
    Xp = grid.states_np(X, X_end)
    if "design" in layout:
        p = layout.get(x0, "design") * sc.p[:, None]
        Xp = np.vstack([Xp, np.tile(p, (1, Xp.shape[1]))])
    Ysi = np.asarray(chain.P.map(grid.n_pts)(Xp))
    if "Y" in layout:  # lifted outputs only
        layout.put(x0, "Y", Ysi / sc.y[:, None])
    if "peak" in layout:
        layout.put(x0, "peak", np.max(np.abs(Ysi[chain.slices["f"]])) / sc.f_ref)
    if "dpeak" in layout:
        layout.put(x0, "dpeak", np.max(np.abs(Ysi[chain.slices["delta"]])) / sc.dref)
