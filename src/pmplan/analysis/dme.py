"""Dynamic manipulability ellipsoids (DME) of the 2PUR-PSR (paper §4, eqs. 45-48).

Read with the symbols of MODEL.md ("Dynamic manipulability"). With J_q = dq/deta,
M_eta the reduced mass matrix and K_p the platform-twist map (t_p = K_p eta_d)::

    M~ = J_q^-T M_eta J_q^-1      (3, 3) [kg]   inertia in actuator space:
                                                f = M~ q_dd + (terms free of accelerations)
    J~ = K_p J_q^-1               (6, 3)        t_p = J~ q_d;  J~_T rows 0-2, J~_R rows 3-5
    A_T = M~ J~_T^+ = M~ J~_T^-1  (3, 3) [kg]   (J~_T is square and regular in the workspace)
    A_R = M~ J~_R^+               (3, 3) [kg m] rank 2, as J~_R (omega_z = -tan(theta) omega_x)

The translational and rotational DMEs (47) are {a : |A_T a| <= 1} (a: platform
acceleration [m/s^2] per unit generalized force, |f~| <= 1 N) and {alpha : |A_R alpha| <= 1}
restricted to the plane of reachable angular accelerations (alpha [rad/s^2]); with
A = U diag(sigma) V^T their semi-axes are 1/sigma_i along the columns of V.
The indices (48) are the ratios of the smallest to the largest non-zero singular
value, w_T = sigma_T,min / sigma_T,max and w_R = sigma_R,2 / sigma_R,1, in (0, 1]
(1: isotropic); w_GT(z), w_GR(z) are their means over the (theta, phi) square.

(The paper prints M~ = (T^T w_CS)^-T T^T M T (T^T w_CS)^-1 and J~ = K_p (T^T w_CS)^-1; with
T^T w_CS = J_q^T that contradicts its own eq. (45), f~ = J_q^-T M_eta K_p^+ t_p_d, whereas
MODEL.md's reading reproduces it: M~ J~^+ = J_q^-T M_eta K_p^+.)

The singular values are computed inside CasADi in closed form from the invariants of
A^T A, formed on A itself (|A|_F^2, the sum of squared 2 x 2 minors, det(A)^2) so that
they keep their relative accuracy near singularities: a trigonometric cubic for A_T, a
quadratic for A_R (whose third singular value is zero). One Function thus evaluates whole
grids through ``map`` (large grids through a JIT-compiled copy, see evaluate_points). The
ellipsoids' directions use numpy's SVD of the same matrices (one pose at a time).

Functions (``dme_functions(robot)``, built once per robot and cached):

- ``dme_matrices``: eta (3,) -> M_tilde (3, 3), J_tilde (6, 3), A_T (3, 3), A_R (3, 3),
  n_R (3,) (unit normal of the plane of reachable angular accelerations)
- ``dme_indices``: eta (3,) -> w_T, w_R [-], sigma_T (3,) [kg], sigma_R (2,) [kg m]
  (singular values, descending), root_args (3,) [m^2] (as ``robot.fn.ik``), rcond_Jq [-]
  (sigma_min / sigma_max of J_q diag(1, 1/l3, 1/l3), the test of Robot.check_poses),
  det_Jq [m^2/rad^2], w_R_proj [-], sigma_R_proj (2,) [rad/s^2 per N]: the same for the
  projection of the full DME (46) on the angular accelerations, the image of |f~| <= 1
  under J~_R M~^-1 (the paper's split (47) is not that projection for rotation)
"""

from __future__ import annotations

import csv
import math
import os
import tempfile
import time
import warnings
import weakref
from dataclasses import dataclass, field
from types import SimpleNamespace

import casadi as ca
import numpy as np

from pmplan.errors import SingularPoseError
from pmplan.model.dynamics import inverse_3x3
from pmplan.model.robot import SINGULAR_RCOND, Robot

__all__ = [
    "DmeEllipsoids",
    "DmeMap",
    "STATUS_BEYOND_SINGULARITY",
    "STATUS_OK",
    "STATUS_SINGULAR",
    "STATUS_UNREACHABLE",
    "dme_ellipsoids",
    "dme_functions",
    "dme_indices",
    "dme_map",
    "evaluate_points",
    "load_dme_map",
    "save_dme_map",
    "write_global_csv",
    "write_map_csv",
]

#: Grid point status codes of a DmeMap.
STATUS_OK = 0
STATUS_UNREACHABLE = 1
STATUS_SINGULAR = 2
#: det J_q has the other sign than at the reference pose (the workspace centre): the
#: point is separated from it by a parallel singularity (det J_q = 0): every path to it
#: crosses one, where the actuators lose control of the platform.
STATUS_BEYOND_SINGULARITY = 3
STATUS_NAMES = {
    STATUS_OK: "ok",
    STATUS_UNREACHABLE: "unreachable",
    STATUS_SINGULAR: "singular",
    STATUS_BEYOND_SINGULARITY: "beyond_singularity",
}

#: A root argument below this fraction of l3^2 (l4^2) counts as singular (as Robot.check_poses).
ROOT_SINGULAR_FRACTION = 1e-10
#: A DME index below this is treated as singular (the ellipsoid has collapsed).
W_SINGULAR = 1e-9
#: Batches of at least this many poses are evaluated by the JIT-compiled Function.
JIT_MIN_POINTS = 20000

_CACHE: weakref.WeakKeyDictionary[Robot, SimpleNamespace] = weakref.WeakKeyDictionary()


# --------------------------------------------------------------------------- symbolic
def _minor_sumsq(A: ca.SX) -> ca.SX:
    """Sum of the squares of all 2 x 2 minors of a 3 x 3 A: the second invariant of A^T A
    (Cauchy-Binet), formed from A itself so that it keeps its relative accuracy when A is
    ill-conditioned (forming A^T A first would square the condition number)."""
    total = 0
    pairs = ((0, 1), (0, 2), (1, 2))
    for i, k in pairs:
        for j, m in pairs:
            total += (A[i, j] * A[k, m] - A[i, m] * A[k, j]) ** 2
    return total


def _singular_values3(A: ca.SX) -> ca.SX:
    """Singular values (3,), descending, of a regular 3 x 3 A, in closed form.

    The largest from the trigonometric solution of the characteristic cubic of
    A^T A / |A|_F^2; the other two from the invariants c2 (sum of squared 2 x 2 minors)
    and c3 = det(A)^2: l2 + l3 = (c2 - c3 / l1) / l1, l2 l3 = c3 / l1.
    """
    c1 = ca.sumsqr(A)
    S = (A.T @ A) / c1
    q = 1.0 / 3.0
    B = S - q * ca.SX.eye(3)
    p = ca.sqrt(ca.fmax(ca.sumsqr(B) / 6.0, 1e-300))
    r = ca.fmin(ca.fmax(ca.det(B / p) / 2.0, -1.0), 1.0)
    l1 = (q + 2 * p * ca.cos(ca.acos(r) / 3.0)) * c1
    c2 = _minor_sumsq(A)
    c3 = ca.det(A) ** 2
    prod = c3 / l1
    s = ca.fmax((c2 - prod) / l1, 0.0)
    l2 = 0.5 * (s + ca.sqrt(ca.fmax(s * s - 4 * prod, 0.0)))
    l3 = prod / l2
    return ca.sqrt(ca.vertcat(l1, l2, l3))


def _singular_values_rank2(A: ca.SX) -> ca.SX:
    """The two non-zero singular values (2,), descending, of a 3 x 3 A of rank 2.

    Roots of x^2 - c1 x + c2 (c1 = |A|_F^2, c2 = sum of squared 2 x 2 minors): the
    characteristic polynomial of A^T A, whose third root is zero.
    """
    c1 = ca.sumsqr(A)
    c2 = _minor_sumsq(A)
    l1 = 0.5 * (c1 + ca.sqrt(ca.fmax(c1 * c1 - 4 * c2, 0.0)))
    return ca.sqrt(ca.vertcat(l1, c2 / l1))


def _build(robot: Robot) -> SimpleNamespace:
    g = robot.params.geometry
    eta = ca.SX.sym("eta", 3)
    K_p, J_q = robot.fn.maps(eta, ca.SX.zeros(3))[:2]
    M_eta = robot.fn.mass_matrix(eta)
    root_args = robot.fn.ik(eta)[3]
    J_q_inv, det_Jq = inverse_3x3(J_q)

    M_t = J_q_inv.T @ M_eta @ J_q_inv
    M_t = 0.5 * (M_t + M_t.T)
    J_t = K_p @ J_q_inv
    J_T, J_R = J_t[:3, :], J_t[3:, :]
    A_T = M_t @ inverse_3x3(J_T)[0]
    # J~_R has rank 2 and its range is that of K_p's angular rows (omega = J_R q_d):
    # with n the unit normal of that range, J_R^+ = J_R^T (J_R J_R^T + n n^T)^-1 exactly.
    n_R = ca.cross(K_p[3:, 2], K_p[3:, 1])  # (sin theta, 0, cos theta) for R_Y R_X
    n_R = n_R / ca.norm_2(n_R)
    J_R_pinv = J_R.T @ inverse_3x3(J_R @ J_R.T + n_R @ n_R.T)[0]
    A_R = M_t @ J_R_pinv

    sig_T = _singular_values3(A_T)
    sig_R = _singular_values_rank2(A_R)
    w_T = sig_T[2] / sig_T[0]
    w_R = sig_R[1] / sig_R[0]
    # The projection of the full DME (46) on the angular accelerations: the image of
    # |f~| <= 1 under J~_R M~^-1 = K_pR M_eta^-1 J_q^T (rank 2). For translation the
    # projection and (47) coincide (J~_T M~^-1 = A_T^-1); for rotation they do not.
    B_R = K_p[3:, :] @ inverse_3x3(M_eta)[0] @ J_q.T
    sig_Rp = _singular_values_rank2(B_R)
    w_Rp = sig_Rp[1] / sig_Rp[0]

    # 2-norm condition of J_q scaled to lengths, as Robot.check_poses (closed form again).
    J_s = J_q @ ca.diag(ca.DM([1.0, 1.0 / g.l3, 1.0 / g.l3]))
    sig_J = _singular_values3(J_s)
    rcond = sig_J[2] / sig_J[0]

    E = ["eta"]
    matrices = ca.Function(
        "dme_matrices",
        [eta],
        ca.cse([M_t, J_t, A_T, A_R, n_R]),
        E,
        ["M_tilde", "J_tilde", "A_T", "A_R", "n_R"],
    )
    indices = ca.Function(
        "dme_indices",
        [eta],
        ca.cse([w_T, w_R, sig_T, sig_R, root_args, rcond, det_Jq, w_Rp, sig_Rp]),
        E,
        ["w_T", "w_R", "sigma_T", "sigma_R", "root_args", "rcond_Jq", "det_Jq"]
        + ["w_R_proj", "sigma_R_proj"],
    )
    return SimpleNamespace(dme_matrices=matrices, dme_indices=indices, _maps={})


def dme_functions(robot: Robot) -> SimpleNamespace:
    """The DME CasADi Functions of a robot (see module doc), built on first use and cached."""
    fns = _CACHE.get(robot)
    if fns is None:
        fns = _build(robot)
        _CACHE[robot] = fns
    return fns


# --------------------------------------------------------------------------- one pose
def _points(eta) -> tuple[np.ndarray, bool]:
    arr = np.asarray(eta, dtype=float)
    if arr.shape == (3,):
        return arr[None, :], True
    if arr.ndim == 2 and arr.shape[1] == 3:
        return arr, False
    raise ValueError(f"eta: expected shape (3,) or (n, 3), got {arr.shape}")


def dme_indices(robot: Robot, eta) -> tuple[float, float] | tuple[np.ndarray, np.ndarray]:
    """(w_T, w_R) [-], each in (0, 1], at eta = (z, theta, phi) [m, rad, rad].

    eta (3,) gives two floats; (n, 3) gives two (n,) arrays. Raises
    UnreachablePoseError / SingularPoseError (naming the pose) at a bad pose; use
    ``dme_map`` to evaluate grids that contain bad points.
    """
    pts, single = _points(eta)
    robot.check_poses(pts)
    out = dme_functions(robot).dme_indices(pts.T)
    w_T = np.asarray(out[0]).ravel()
    w_R = np.asarray(out[1]).ravel()
    bad = ~((w_T > W_SINGULAR) & (w_R > W_SINGULAR) & np.isfinite(w_T) & np.isfinite(w_R))
    if np.any(bad):
        k = int(np.argmax(bad))
        raise SingularPoseError(pts[k], f"singular DME: w_T = {w_T[k]:.3g}, w_R = {w_R[k]:.3g}")
    if single:
        return float(w_T[0]), float(w_R[0])
    return w_T, w_R


@dataclass(frozen=True)
class DmeEllipsoids:
    """The dynamic manipulability ellipsoids at one pose (paper eqs. 46-48).

    eta (3,) [m, rad, rad]. M_tilde (3, 3) [kg]: actuator-space inertia;
    J_tilde (6, 3): platform twist (P_m_d [m/s], omega [rad/s]) per actuator rate q_d [m/s].
    A_T = M~ J~_T^+ (3, 3) [kg], A_R = M~ J~_R^+ (3, 3) [kg m].
    sigma_T (3,) [kg], sigma_R (2,) [kg m]: non-zero singular values, descending.
    semi_axes_T (3,) [m/s^2 per N], descending (1 / sigma_T reversed), along the columns of
    directions_T (3, 3) (base axes, unit): the platform accelerations reachable with
    |f~| <= 1 N. semi_axes_R (2,) [rad/s^2 per N], descending, along the columns of
    directions_R (3, 2);
    normal_R (3,): the angular-acceleration direction no actuation can produce
    (proportional to (sin theta, 0, cos theta)). w_T, w_R [-]: the indices.
    """

    eta: np.ndarray
    M_tilde: np.ndarray
    J_tilde: np.ndarray
    A_T: np.ndarray
    A_R: np.ndarray
    sigma_T: np.ndarray
    sigma_R: np.ndarray
    semi_axes_T: np.ndarray
    directions_T: np.ndarray
    semi_axes_R: np.ndarray
    directions_R: np.ndarray
    normal_R: np.ndarray
    w_T: float
    w_R: float


def dme_ellipsoids(robot: Robot, eta) -> DmeEllipsoids:
    """The DMEs at one pose eta (3,) [m, rad, rad]; raises PoseError at a bad pose."""
    pts, single = _points(eta)
    if not single:
        raise ValueError("dme_ellipsoids takes one pose (3,); use dme_map for grids")
    w_T, w_R = dme_indices(robot, pts[0])
    M_t, J_t, A_T, A_R, n_R = (np.asarray(v) for v in dme_functions(robot).dme_matrices(pts[0]))
    _, s_T, Vt_T = np.linalg.svd(A_T)
    _, s_R, Vt_R = np.linalg.svd(A_R)
    return DmeEllipsoids(
        eta=pts[0].copy(),
        M_tilde=M_t,
        J_tilde=J_t,
        A_T=A_T,
        A_R=A_R,
        sigma_T=s_T,
        sigma_R=s_R[:2],
        semi_axes_T=1.0 / s_T[::-1],
        directions_T=Vt_T[::-1].T,
        semi_axes_R=1.0 / s_R[1::-1],
        directions_R=Vt_R[1::-1].T,
        normal_R=n_R.ravel(),
        w_T=w_T,
        w_R=w_R,
    )


# --------------------------------------------------------------------------- grids
@dataclass
class DmeMap:
    """DME indices on a grid z x theta x phi, with the status of every point.

    z (nz,) [m], theta (nt,) [rad], phi (np,) [rad]: the grid axes.
    w_T, w_R: (nz, nt, np) masked arrays [-]; masked where status != STATUS_OK (the
    data underneath are 0 there and carry no meaning; never NaN).
    status (nz, nt, np) int8: STATUS_OK 0, STATUS_UNREACHABLE 1, STATUS_SINGULAR 2,
    STATUS_BEYOND_SINGULARITY 3 (see evaluate_points).
    w_GT, w_GR (nz,) masked arrays [-]: means of w_T, w_R over the valid points of the
    (theta, phi) square at each height (trapezoidal weights: the integral of eq. 48 divided
    by the valid area); masked where no point of the square is valid.
    valid_fraction (nz,): valid share of the square's area. det_Jq (nz, nt, np) masked
    array [m^2/rad^2]: det(dq/deta), masked where unreachable (its sign change locates the
    parallel singularity). w_R_proj (nz, nt, np), w_GR_proj (nz,) masked arrays [-]: the
    rotational index of the projection of the full DME (46) on the angular accelerations
    (sigma_2 / sigma_1 of J~_R M~^-1), an alternative to the paper's split (47), same masks.
    robot: the robot's name; seconds: wall time of the evaluation [s].
    """

    z: np.ndarray
    theta: np.ndarray
    phi: np.ndarray
    w_T: np.ma.MaskedArray
    w_R: np.ma.MaskedArray
    status: np.ndarray
    w_GT: np.ma.MaskedArray
    w_GR: np.ma.MaskedArray
    valid_fraction: np.ndarray
    det_Jq: np.ma.MaskedArray | None = None
    w_R_proj: np.ma.MaskedArray | None = None
    w_GR_proj: np.ma.MaskedArray | None = None
    robot: str = ""
    seconds: float = 0.0
    meta: dict = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int, int]:
        """(nz, nt, np)."""
        return self.status.shape  # type: ignore[return-value]

    def counts(self) -> dict[str, int]:
        """Number of grid points of each status."""
        return {name: int(np.sum(self.status == code)) for code, name in STATUS_NAMES.items()}


#: Rows of the stacked output of the batch Function: w_T, w_R, sigma_T (3), sigma_R (2),
#: root_args (3), rcond_Jq, det_Jq, w_R_proj, sigma_R_proj (2).
_STACK = 15


def _stacked(robot: Robot, jit: bool) -> ca.Function:
    """dme_indices with its outputs stacked in one (12,) column, optionally compiled to
    machine code by CasADi's JIT (the system C compiler); built once per robot. Falls back
    (with a warning) to the virtual machine where no compiler works."""
    fns = dme_functions(robot)
    key = "_jit" if jit else "_vm"
    if not hasattr(fns, key):
        eta = ca.SX.sym("eta", 3)
        expr = [ca.vertcat(*fns.dme_indices.call([eta]))]
        fn = None
        if jit:
            tmp = tempfile.gettempdir() + os.sep
            opts = {
                "jit": True,
                "compiler": "shell",
                "jit_options": {"flags": ["-O2"], "verbose": False, "directory": tmp},
                "jit_name": "pmplan_dme_jit",
                "jit_cleanup": True,
            }
            try:
                fn = ca.Function("dme_stacked_jit", [eta], expr, ["eta"], ["out"], opts)
            except RuntimeError as exc:  # no working C compiler
                warnings.warn(
                    f"CasADi JIT unavailable, DME maps run uncompiled: {exc}", stacklevel=3
                )
        if fn is None:
            fn = ca.Function("dme_stacked", [eta], expr, ["eta"], ["out"])
        setattr(fns, key, fn)
    return getattr(fns, key)


def _mapped(robot: Robot, n: int, workers: int, jit: bool):
    """(mapped Function, its buffer, its trigger) for batches of n poses."""
    fns = dme_functions(robot)
    key = (n, workers, jit)
    if key not in fns._maps:
        f = _stacked(robot, jit)
        mf = f.map(n, "thread", workers) if workers > 1 else f.map(n)
        buf, trigger = mf.buffer()
        fns._maps[key] = (mf, buf, trigger)
    return fns._maps[key]


def evaluate_points(
    robot: Robot,
    eta: np.ndarray,
    chunk: int = 8192,
    workers: int | None = None,
    reference_eta=None,
    jit: bool | None = None,
) -> dict[str, np.ndarray]:
    """Batched DME at n poses, never raising for a bad pose.

    eta (n, 3) [m, rad, rad]. Returns w_T, w_R (n,) (0 where status != 0), status (n,) int8
    (STATUS_*), sigma_T (n, 3), sigma_R (n, 2) (0 where status != 0), rcond_Jq (n,),
    det_Jq (n,). A point is unreachable where a root argument of the inverse kinematics
    is negative; singular where one is below ROOT_SINGULAR_FRACTION of l3^2 (l4^2), where
    rcond_Jq < SINGULAR_RCOND (both as Robot.check_poses) or where an index is below
    W_SINGULAR; beyond_singularity where det J_q has the other sign than at
    ``reference_eta`` (default: the workspace centre). Evaluated in chunks of ``chunk``
    points through one mapped CasADi Function (``workers`` threads; default 1).
    jit: compile the Function with the C compiler first (about 1 s once per robot, then
    about 10 times faster); None: for JIT_MIN_POINTS points or more. The mapped Functions
    and their I/O buffers are cached per robot: not for concurrent calls on one robot.
    """
    pts = np.ascontiguousarray(np.asarray(eta, dtype=float).reshape(-1, 3))
    n = pts.shape[0]
    if workers is None:
        workers = 1  # threads did not pay on the 2-CPU test machine (benchmarks/bench_dme.py)
    n_chunks = max(1, math.ceil(n / max(1, chunk)))
    chunk = math.ceil(n / n_chunks)  # equal chunks: the last one needs little padding
    if jit is None:
        jit = n >= JIT_MIN_POINTS
    _, buf, trigger = _mapped(robot, chunk, workers, jit)
    out = np.empty((n_chunks * chunk, _STACK))  # column-major (15, n): row k is pose k
    block = np.empty((chunk, 3))
    for c in range(n_chunks):
        s, e = c * chunk, min((c + 1) * chunk, n)
        block[: e - s] = pts[s:e]
        block[e - s :] = pts[s]  # pad the last chunk with its first point
        res = out[c * chunk : (c + 1) * chunk]
        buf.set_arg(0, memoryview(block))
        buf.set_res(0, memoryview(res))
        trigger()
    out = out[:n]
    w_T, w_R = out[:, 0], out[:, 1]
    sig_T, sig_R, root_args = out[:, 2:5], out[:, 5:7], out[:, 7:10]
    rcond, det = out[:, 10], out[:, 11]
    w_Rp = out[:, 12]
    ref = robot.params.workspace.centre if reference_eta is None else reference_eta
    ref_sign = np.sign(float(dme_functions(robot).dme_indices(np.asarray(ref, float))[6]))
    g = robot.params.geometry
    scale = np.array([g.l3**2, g.l3**2, g.l4**2])
    finite = np.all(np.isfinite(pts), axis=1)
    unreachable = ~finite | np.any(~(root_args >= 0.0), axis=1)
    singular = (
        np.any(root_args < ROOT_SINGULAR_FRACTION * scale, axis=1)
        | ~(rcond >= SINGULAR_RCOND)
        | ~(w_T > W_SINGULAR)
        | ~(w_R > W_SINGULAR)
        | ~(w_Rp > W_SINGULAR)
    )
    beyond = ~(np.sign(det) == ref_sign)
    status = np.select(
        [unreachable, singular, beyond],
        [STATUS_UNREACHABLE, STATUS_SINGULAR, STATUS_BEYOND_SINGULARITY],
        STATUS_OK,
    ).astype(np.int8)
    ok = status == STATUS_OK
    clean = {
        "w_T": np.where(ok, w_T, 0.0),
        "w_R": np.where(ok, w_R, 0.0),
        "w_R_proj": np.where(ok, w_Rp, 0.0),
        "sigma_T": np.where(ok[:, None], sig_T, 0.0),
        "sigma_R": np.where(ok[:, None], sig_R, 0.0),
        "rcond_Jq": np.where(np.isfinite(rcond), rcond, 0.0),
        "det_Jq": np.where(np.isfinite(det), det, 0.0),
        "status": status,
    }
    return clean


def _trapezoid_weights(x: np.ndarray) -> np.ndarray:
    if x.size == 1:
        return np.ones(1)
    w = np.zeros_like(x, dtype=float)
    d = np.diff(x)
    w[:-1] += d / 2
    w[1:] += d / 2
    return w


def dme_map(
    robot: Robot,
    z=None,
    theta=None,
    phi=None,
    *,
    nz: int = 61,
    ntheta: int = 41,
    nphi: int = 41,
    chunk: int = 8192,
    workers: int | None = None,
    reference_eta=None,
    jit: bool | None = None,
) -> DmeMap:
    """DME indices over the grid z x theta x phi (default: the robot's workspace box).

    z, theta, phi: grid axes (1-D) [m], [rad], [rad]; any left None spans the
    workspace with nz, ntheta, nphi points. See DmeMap and evaluate_points.
    """
    ws = robot.params.workspace
    z = np.linspace(*ws.z, nz) if z is None else np.atleast_1d(np.asarray(z, float))
    theta = (
        np.linspace(*ws.theta, ntheta) if theta is None else np.atleast_1d(np.asarray(theta, float))
    )
    phi = np.linspace(*ws.phi, nphi) if phi is None else np.atleast_1d(np.asarray(phi, float))
    for name, ax in (("z", z), ("theta", theta), ("phi", phi)):
        if ax.ndim != 1 or ax.size == 0 or not np.all(np.isfinite(ax)):
            raise ValueError(f"{name}: expected a non-empty 1-D array of finite numbers")
    Z, TH, PH = np.meshgrid(z, theta, phi, indexing="ij")
    t0 = time.perf_counter()
    res = evaluate_points(
        robot,
        np.column_stack([Z.ravel(), TH.ravel(), PH.ravel()]),
        chunk,
        workers,
        reference_eta,
        jit,
    )
    seconds = time.perf_counter() - t0
    shape = Z.shape
    status = res["status"].reshape(shape)
    mask = status != STATUS_OK
    w_T = np.ma.MaskedArray(res["w_T"].reshape(shape), mask=mask)
    w_R = np.ma.MaskedArray(res["w_R"].reshape(shape), mask=mask)
    wa = np.outer(_trapezoid_weights(theta), _trapezoid_weights(phi))[None, :, :] * ~mask
    area = wa.sum(axis=(1, 2))
    total = _trapezoid_weights(theta).sum() * _trapezoid_weights(phi).sum()
    has = area > 0
    safe = np.where(has, area, 1.0)
    w_GT = np.ma.MaskedArray(np.where(has, (wa * w_T.data).sum(axis=(1, 2)) / safe, 0.0), ~has)
    w_GR = np.ma.MaskedArray(np.where(has, (wa * w_R.data).sum(axis=(1, 2)) / safe, 0.0), ~has)
    w_Rp = np.ma.MaskedArray(res["w_R_proj"].reshape(shape), mask=mask)
    w_GRp = np.ma.MaskedArray(np.where(has, (wa * w_Rp.data).sum(axis=(1, 2)) / safe, 0.0), ~has)
    return DmeMap(
        z=z,
        theta=theta,
        phi=phi,
        w_T=w_T,
        w_R=w_R,
        status=status,
        w_GT=w_GT,
        w_GR=w_GR,
        valid_fraction=area / total if total > 0 else has.astype(float),
        det_Jq=np.ma.MaskedArray(
            np.where(status == STATUS_UNREACHABLE, 0.0, res["det_Jq"].reshape(shape)),
            mask=status == STATUS_UNREACHABLE,
        ),
        w_R_proj=w_Rp,
        w_GR_proj=w_GRp,
        robot=robot.params.name,
        seconds=seconds,
    )


# --------------------------------------------------------------------------- files
#: Keys of the NPZ file written by save_dme_map (SI units, arrays as in DmeMap).
NPZ_KEYS = (
    "z",
    "theta",
    "phi",
    "w_T",
    "w_R",
    "status",
    "w_GT",
    "w_GR",
    "w_G_valid",
    "valid_fraction",
    "det_Jq",
    "w_R_proj",
    "w_GR_proj",
)


def save_dme_map(path, m: DmeMap) -> None:
    """Write a DmeMap as NPZ.

    Keys: z (nz,) [m], theta (nt,), phi (np,) [rad]; w_T, w_R (nz, nt, np) [-] (0 where
    status != 0: no value); status (nz, nt, np) int8 (0 ok, 1 unreachable, 2 singular,
    3 beyond a singularity); w_GT, w_GR (nz,) [-] (0 where w_G_valid is False);
    w_G_valid (nz,) bool; valid_fraction (nz,) [-]; det_Jq (nz, nt, np) [m^2/rad^2]
    (0 where unreachable); w_R_proj (nz, nt, np), w_GR_proj (nz,) [-] (as w_R, w_GR; see
    DmeMap); robot (str).
    """
    np.savez_compressed(
        path,
        z=m.z,
        theta=m.theta,
        phi=m.phi,
        w_T=m.w_T.filled(0.0),
        w_R=m.w_R.filled(0.0),
        status=m.status,
        w_GT=m.w_GT.filled(0.0),
        w_GR=m.w_GR.filled(0.0),
        w_G_valid=~np.ma.getmaskarray(m.w_GT),
        valid_fraction=m.valid_fraction,
        det_Jq=np.zeros(m.status.shape) if m.det_Jq is None else m.det_Jq.filled(0.0),
        w_R_proj=np.zeros(m.status.shape) if m.w_R_proj is None else m.w_R_proj.filled(0.0),
        w_GR_proj=np.zeros(m.z.shape) if m.w_GR_proj is None else m.w_GR_proj.filled(0.0),
        robot=np.array(m.robot),
    )


def load_dme_map(path) -> DmeMap:
    """Read an NPZ written by save_dme_map back into a DmeMap (masks restored)."""
    with np.load(path) as d:
        status = d["status"]
        mask = status != STATUS_OK
        gmask = ~d["w_G_valid"]
        return DmeMap(
            z=d["z"],
            theta=d["theta"],
            phi=d["phi"],
            w_T=np.ma.MaskedArray(d["w_T"], mask=mask),
            w_R=np.ma.MaskedArray(d["w_R"], mask=mask),
            status=status,
            w_GT=np.ma.MaskedArray(d["w_GT"], mask=gmask),
            w_GR=np.ma.MaskedArray(d["w_GR"], mask=gmask),
            valid_fraction=d["valid_fraction"],
            det_Jq=np.ma.MaskedArray(d["det_Jq"], mask=status == STATUS_UNREACHABLE),
            w_R_proj=np.ma.MaskedArray(d["w_R_proj"], mask=mask),
            w_GR_proj=np.ma.MaskedArray(d["w_GR_proj"], mask=gmask),
            robot=str(d["robot"]),
        )


def _write_rows(path, header: list[str], rows) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)


def write_map_csv(path, m: DmeMap) -> None:
    """CSV of every grid point: z [m], theta, phi [rad], status (ok / unreachable /
    singular / beyond_singularity), w_T, w_R [-] (empty cells where status is not ok)."""
    Z, TH, PH = np.meshgrid(m.z, m.theta, m.phi, indexing="ij")
    ok = (m.status == STATUS_OK).ravel()

    def cell(v, k):
        return repr(float(v)) if k else ""

    rows = (
        (
            repr(float(z)),
            repr(float(t)),
            repr(float(p)),
            STATUS_NAMES[int(st)],
            cell(a, k),
            cell(b, k),
        )
        for z, t, p, st, a, b, k in zip(
            Z.ravel(),
            TH.ravel(),
            PH.ravel(),
            m.status.ravel(),
            m.w_T.data.ravel(),
            m.w_R.data.ravel(),
            ok,
            strict=True,
        )
    )
    _write_rows(path, ["z", "theta", "phi", "status", "w_T", "w_R"], rows)


def write_global_csv(path, m: DmeMap) -> None:
    """CSV per height: z [m], w_GT, w_GR [-] (empty where no point of the square is valid),
    valid_fraction [-] (valid share of the (theta, phi) square)."""
    has = ~np.ma.getmaskarray(m.w_GT)
    rows = (
        (repr(float(z)), repr(float(a)) if k else "", repr(float(b)) if k else "", repr(float(v)))
        for z, a, b, v, k in zip(m.z, m.w_GT.data, m.w_GR.data, m.valid_fraction, has, strict=True)
    )
    _write_rows(path, ["z", "w_GT", "w_GR", "valid_fraction"], rows)
