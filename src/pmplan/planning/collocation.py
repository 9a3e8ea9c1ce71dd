"""Collocation on [0, 1]: coefficients, the distinct points of a mesh, the dynamics.

On each interval k of length h_k the chain state x = (p, p_d, p_dd) (3n,) is the
Lagrange polynomial through its values X_k,j at tau_0 = 0 and the d collocation
points, the jerk u_k (n,) constant, and

    sum_j C[j, r] X_k,j = h_k F(X_k,r, u_k)        r = 1..d     (collocation)
    X_k+1,0 - sum_j D_j X_k,j = 0                               (continuity)

with F(x, u) = (p_d, p_dd, u). Radau's tau_d = 1 is the next interval's tau_0.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from pmplan.planning.layout import Constraints


def collocation_coefficients(
    degree: int, scheme: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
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


@dataclass(frozen=True)
class PointGrid:
    """The distinct points where the model is evaluated, in stage order.

    index (N, d+1): the column of each (interval, tau_j) among the points (Radau:
    tau_d of interval k is tau_0 of k+1, of the last interval the final state);
    end_index: the final state's column; mid (len(tau)-1, len(tau)): Lagrange rows of
    the midpoints between consecutive tau (empty without midpoint checks); n_pts:
    number of points = (N d or N (d+1)) + 1 + N len(mid).
    """

    index: np.ndarray
    end_index: int
    mid: np.ndarray
    n_pts: int

    @staticmethod
    def make(N: int, tau: np.ndarray, radau: bool, midpoints: bool) -> PointGrid:
        """The grid of N intervals with collocation points tau (d+1,)."""
        d = len(tau) - 1
        per = d if radau else d + 1
        index = np.arange(N * per).reshape(N, per)
        end = N * per
        if radau:
            nxt = np.append(index[1:, 0], end)
            index = np.column_stack([index, nxt])
        mid = (
            lagrange_matrix(tau, 0.5 * (tau[:-1] + tau[1:])) if midpoints else np.zeros((0, d + 1))
        )
        return PointGrid(index, end, mid, end + 1 + N * mid.shape[0])

    def states(self, X: list[ca.MX], X_end: ca.MX) -> ca.MX:
        """The chain states at the points (nx, n_pts): X[k] (nx, d+1) per interval."""
        cols = [X[k][:, j] for k in range(len(X)) for j in range(self._per)]
        cols.append(X_end)
        for k in range(len(X)):
            cols += [X[k] @ ca.DM(row) for row in self.mid]
        return ca.horzcat(*cols)

    def states_np(self, X: np.ndarray, X_end: np.ndarray) -> np.ndarray:
        """The same for numbers: X (nx, N, d+1), X_end (nx,) -> (nx, n_pts)."""
        nx, N, _ = X.shape
        cols = [X[:, k, : self._per] for k in range(N)]
        out = [np.hstack(cols), X_end[:, None]]
        out += [X[:, k, :] @ self.mid.T for k in range(N)]
        return np.hstack(out)

    def stage_of_points(self) -> np.ndarray:
        """The stage (n_pts,) of every point: interval k, or N for the final state."""
        N = self.index.shape[0]
        stage = np.empty(self.n_pts, dtype=int)
        stage[: self.end_index] = np.repeat(np.arange(N), self._per)
        stage[self.end_index] = N
        stage[self.end_index + 1 :] = np.repeat(np.arange(N), self.mid.shape[0])
        return stage

    @property
    def _per(self) -> int:
        """Distinct points per interval (d for Radau, d+1 for Legendre)."""
        return self.end_index // self.index.shape[0]


def add_dynamics(
    cons: Constraints,
    X: list[ca.MX],
    X_end: ca.MX,
    U: ca.MX,
    hk: ca.MX,
    C: np.ndarray,
    D: np.ndarray,
    x_scale: np.ndarray,
    Xs: list[ca.MX],
    Xs_end: ca.MX,
) -> None:
    """Collocation and continuity equalities (scaled by the state scale, times N).

    X: N states (nx, d+1) [SI]; X_end (nx,); U (n, N) jerks; hk (N,) lengths [s];
    Xs, Xs_end: the same states scaled (X = x_scale Xs: the continuity is written in them).
    One block "dynamics" (nx (d+1), N), in stage order: interval k in column k, its
    d collocation equalities (nx each) and then its continuity (nx).
    """
    N, d, n = len(X), C.shape[0] - 1, U.shape[0]
    inv_x = ca.DM(1.0 / x_scale)
    cols = []
    for k in range(N):
        rows = []
        for r in range(1, d + 1):
            xp = sum(C[j, r] * X[k][:, j] for j in range(d + 1))
            rhs = ca.vertcat(X[k][n:, r], U[:, k])
            rows.append(N * inv_x * (xp - hk[k] * rhs))
        # in the scaled variables: x_k+1 - F(x_k, u_k) with exactly 1 on x_k+1 (fatrop's form)
        x_end_k = sum(D[j] * Xs[k][:, j] for j in range(d + 1))
        nxt = Xs[k + 1][:, 0] if k < N - 1 else Xs_end
        rows.append(nxt - x_end_k)
        cols.append(ca.vertcat(*rows))
    doc = "column k: sum_j C[j,r] X_j - h F(X_r, u) (r = 1..d), then X_next,0 - sum_j D_j X_j"
    cons.add("dynamics", ca.horzcat(*cols), 0.0, 0.0, doc)
