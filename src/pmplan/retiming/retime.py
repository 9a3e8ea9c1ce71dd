"""Time-optimal retiming along a fixed path with TOPP-RA: the only module importing toppra.

Along a path eta(s), s in [0, 1] (``pmplan.motion.path.GeometricPath``), the motion is
fixed by s(t): eta_d = eta_s s_d and eta_dd = eta_s s_dd + eta_ss s_d^2. The
actuator forces f = J_q^-T (M_eta eta_dd + h(eta, eta_d)) are then

    f(s) = a(s) s_dd + b(s) s_d^2 + c(s),
    a = J_q^-T M_eta eta_s,  b = J_q^-T (M_eta eta_ss + h_2(eta, eta_s)),  c = J_q^-T h(eta, 0),

with h_2 the part of the bias quadratic in the velocity (h(eta, v) - h(eta, 0)).
The actuator speeds are q_d = J_q eta_s s_d, so |q_d_i| <= q_d_max_i bounds
s_d^2 <= (q_d_max_i / |(J_q eta_s)_i|)^2; likewise an eta_d limit. TOPP-RA finds
the largest s_d(s) under these limits (a second-order constraint on (s_dd, s_d^2)
and bounds on s_d^2), discretized on the gridpoints with the "interpolation"
scheme (each stage holds at both its ends), solved with the Seidel LP solver.
The time law between gridpoints is of constant s_dd (toppra's
``ParametrizeConstAccel``; its spline parametrizer overshoots the limits).

Every result is re-evaluated on a dense time grid with the model's closed-form
inverse dynamics (``Robot.actuation_forces``), and must keep forces and speeds
within (1 + VERIFY_RTOL) times their limits.

    result = retime(robot, path, RetimeLimits(f_max=300.0), gridpoints=200)
    result.duration, result.trajectory, result.active
"""

from __future__ import annotations

import logging
import tempfile
import time
import weakref
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint
from toppra.interpolator import AbstractGeometricPath

from pmplan.errors import SolveError, VerificationError
from pmplan.model.robot import Robot
from pmplan.motion.path import GeometricPath
from pmplan.motion.trajectory import Trajectory, motion_columns

__all__ = [
    "ACTIVE_RTOL",
    "VERIFY_RTOL",
    "RetimeLimits",
    "RetimeResult",
    "path_coefficients",
    "retime",
]

#: A limit counts as active where its usage |value| / limit is at least 1 - ACTIVE_RTOL.
ACTIVE_RTOL = 0.02
#: Forces and speeds on the dense grid may exceed their limits by this fraction at most.
VERIFY_RTOL = 1e-3
#: Dense path samples (per gridpoint interval) on which reachability is checked.
POSE_CHECK_REFINE = 2

_COEFFICIENT_FUNCTIONS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

# toppra logs a warning for every failed parameterization; we raise SolveError instead.
logging.getLogger("toppra").setLevel(logging.ERROR)


@dataclass(frozen=True)
class RetimeLimits:
    """Limits of the retimed motion (SI units; None: no limit).

    f_max (3,) [N]: |f_i| <= f_max_i; q_d_max (3,) [m/s]: |q_d_i| <= q_d_max_i;
    eta_d_max (3,) [m/s, rad/s, rad/s]: |eta_d_j| <= eta_d_max_j.
    Scalars are broadcast to (3,).
    """

    f_max: np.ndarray | None = None
    q_d_max: np.ndarray | None = None
    eta_d_max: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("f_max", "q_d_max", "eta_d_max"):
            v = getattr(self, name)
            if v is None:
                continue
            arr = np.broadcast_to(np.asarray(v, dtype=float), (3,)).copy()
            if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
                raise ValueError(f"limits.{name} = {arr.tolist()}: every limit must be > 0")
            object.__setattr__(self, name, arr)
        if self.f_max is None and self.q_d_max is None and self.eta_d_max is None:
            raise ValueError("limits: give at least one of f_max, q_d_max, eta_d_max")

    @classmethod
    def coerce(cls, limits) -> RetimeLimits:
        """A RetimeLimits from any object with attributes f_max, q_d_max, eta_d_max (or a dict)."""
        if isinstance(limits, cls):
            return limits
        if isinstance(limits, dict):
            return cls(**{k: limits.get(k) for k in ("f_max", "q_d_max", "eta_d_max")})
        return cls(*(getattr(limits, k, None) for k in ("f_max", "q_d_max", "eta_d_max")))

    def names(self) -> list[str]:
        """Names of the limited quantities, in the column order of RetimeResult.usage."""
        out = []
        if self.f_max is not None:
            out += ["f1", "f2", "f3"]
        if self.q_d_max is not None:
            out += ["q1_d", "q2_d", "q3_d"]
        if self.eta_d_max is not None:
            out += ["z_d", "theta_d", "phi_d"]
        return out


@dataclass
class RetimeResult:
    """A time-optimal motion along a path, verified on a dense time grid.

    duration [s]; trajectory: the motion on the dense uniform time grid, with
    extra columns s [-], s_d [1/s], s_dd [1/s^2], x, y [m], q1..q3 [m],
    q1_d..q3_d [m/s], f1..f3 [N] (forces by the closed-form model).
    usage (n, k): |value| / limit of each limited quantity (names in
    limit_names) on the dense grid; active (n,): the most used limit's name
    where its usage >= 1 - ACTIVE_RTOL, else "" (no limit active).
    gridpoints (N+1,), s_d_grid (N+1,) [1/s], s_dd_grid (N,) [1/s^2], and the
    controllable set K (N+1, 2) [1/s^2] (bounds of s_d^2) from toppra;
    status: toppra's return code; max_usage: the largest usage on the dense grid;
    timings [s]: "model" (path coefficients, all gridpoints at once), "toppra"
    (its set-up, controllable sets and forward pass, model time excluded),
    "verify" (time law, dense-grid forces and speeds by the model), "pose_check"
    (Robot.check_poses at POSE_CHECK_REFINE samples per stage).
    """

    duration: float
    trajectory: Trajectory
    usage: np.ndarray
    limit_names: list[str]
    active: np.ndarray
    gridpoints: np.ndarray
    s_d_grid: np.ndarray
    s_dd_grid: np.ndarray
    K: np.ndarray
    status: str
    limits: RetimeLimits
    path_label: str = ""
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def max_usage(self) -> float:
        """Largest |value| / limit over the dense grid and all limits [-]."""
        return float(self.usage.max())

    def active_fraction(self) -> dict[str, float]:
        """Share of the dense time samples where each limit is the active one [-]."""
        n = self.active.size
        out = {name: float(np.sum(self.active == name)) / n for name in self.limit_names}
        out["none"] = float(np.sum(self.active == "")) / n
        return out

    def summary(self) -> dict:
        """A JSON-ready summary (SI units)."""
        cols = self.trajectory.extra
        f = np.column_stack([cols[f"f{i}"] for i in (1, 2, 3)])
        q_d = np.column_stack([cols[f"q{i}_d"] for i in (1, 2, 3)])
        return {
            "duration_s": self.duration,
            "status": self.status,
            "path": self.path_label,
            "gridpoints": int(self.gridpoints.size),
            "dense_samples": int(self.trajectory.t.size),
            "limits": {
                "f_max_N": self.limits.f_max,
                "q_d_max_m_per_s": self.limits.q_d_max,
                "eta_d_max": self.limits.eta_d_max,
            },
            "max_usage": self.max_usage,
            "max_usage_by_limit": dict(
                zip(self.limit_names, self.usage.max(axis=0).tolist(), strict=True)
            ),
            "active_fraction": self.active_fraction(),
            "peak_abs_force_N": np.abs(f).max(axis=0),
            "peak_abs_q_d_m_per_s": np.abs(q_d).max(axis=0),
            "timings_s": self.timings,
        }


# --------------------------------------------------------------- the model
def path_coefficients(robot: Robot, jit: bool = False) -> ca.Function:
    """Function 'path_coefficients': (eta, eta_s, eta_ss) -> a, b, c [N], q_s [m] (3,) each.

    f = a s_dd + b s_d^2 + c (see the module docstring) and q_d = q_s s_d, built
    from robot.fn.mass_matrix, robot.fn.bias and robot.fn.maps (J_q), with common
    subexpressions eliminated. Called with (3, n) inputs it evaluates n path
    points at once. jit: compile it to C (needs a C compiler; about 1.5 s once,
    then about 5x faster). Built once per robot and jit choice.
    """
    cached = _COEFFICIENT_FUNCTIONS.get(robot, {}).get(jit)
    if cached is not None:
        return cached
    eta = ca.SX.sym("eta", 3)
    eta_s = ca.SX.sym("eta_s", 3)
    eta_ss = ca.SX.sym("eta_ss", 3)
    zero = ca.SX.zeros(3)
    M = robot.fn.mass_matrix(eta)
    h0 = robot.fn.bias(eta, zero)
    h2 = robot.fn.bias(eta, eta_s) - h0
    J_q = robot.fn.maps(eta, zero)[1]
    JT = J_q.T
    a = ca.solve(JT, M @ eta_s)
    b = ca.solve(JT, M @ eta_ss + h2)
    c = ca.solve(JT, h0)
    opts: dict = {"cse": True}
    if jit:
        jit_opts = {"flags": ["-O2"], "directory": tempfile.gettempdir()}
        opts.update({"jit": True, "compiler": "shell", "jit_options": jit_opts})
    fn = ca.Function(
        "path_coefficients",
        [eta, eta_s, eta_ss],
        [a, b, c, J_q @ eta_s],
        ["eta", "eta_s", "eta_ss"],
        ["a", "b", "c", "q_s"],
        opts,
    )
    _COEFFICIENT_FUNCTIONS.setdefault(robot, {})[jit] = fn
    return fn


def _motion_function(robot: Robot) -> ca.Function:
    """Function 'retime_motion': (eta, eta_d, eta_dd) -> f [N], q_d [m/s], q [m], P_m [m].

    f by robot.fn.inverse_dynamics (the closed-form model), q_d = J_q eta_d with
    J_q from robot.fn.maps, q and P_m from robot.fn.ik; common subexpressions
    eliminated. Built once per robot.
    """
    cached = _COEFFICIENT_FUNCTIONS.get(robot, {}).get("motion")
    if cached is not None:
        return cached
    eta = ca.SX.sym("eta", 3)
    eta_d = ca.SX.sym("eta_d", 3)
    eta_dd = ca.SX.sym("eta_dd", 3)
    f = robot.fn.inverse_dynamics(eta, eta_d, eta_dd)
    J_q = robot.fn.maps(eta, eta_d)[1]
    ik = robot.fn.ik(eta)
    fn = ca.Function(
        "retime_motion",
        [eta, eta_d, eta_dd],
        [f, J_q @ eta_d, ik[0], ik[1]],
        ["eta", "eta_d", "eta_dd"],
        ["f", "q_d", "q", "P"],
        {"cse": True},
    )
    _COEFFICIENT_FUNCTIONS.setdefault(robot, {})["motion"] = fn
    return fn


class _ToppraPath(AbstractGeometricPath):
    """A GeometricPath seen by toppra: path(s, order) -> (n, 3) or (3,)."""

    def __init__(self, path: GeometricPath):
        self._path = path

    def __call__(self, path_positions, order: int = 0):
        if order == 0:
            return self._path.eta(path_positions)
        if order == 1:
            return self._path.eta_s(path_positions)
        if order == 2:
            return self._path.eta_ss(path_positions)
        if order == 3:
            return self._path.eta_sss(path_positions)
        raise ValueError(f"path derivative of order {order} not available")

    @property
    def dof(self) -> int:
        return 3

    @property
    def path_interval(self):
        return np.array([0.0, 1.0])


class _Coefficients:
    """a, b, c, q_s and eta_s on the gridpoints, computed once for all constraints."""

    def __init__(self, robot: Robot, path: GeometricPath, gridpoints: np.ndarray, jit: bool):
        t0 = time.perf_counter()
        self.eta = path.eta(gridpoints)
        self.eta_s = path.eta_s(gridpoints)
        eta_ss = path.eta_ss(gridpoints)
        out = path_coefficients(robot, jit)(self.eta.T, self.eta_s.T, eta_ss.T)
        self.a, self.b, self.c, self.q_s = (np.asarray(v).T for v in out)
        self.seconds = time.perf_counter() - t0


class ActuatorForceConstraint(toppra.constraint.SecondOrderConstraint):
    """|f_i| <= f_max_i with f = a(s) s_dd + b(s) s_d^2 + c(s): toppra's second-order form.

    F = [I; -I] (6, 3), g = [f_max; f_max] (6,). The coefficients a, b, c (N+1, 3)
    [N] come from path_coefficients, evaluated at all gridpoints in one call
    (toppra's own SecondOrderConstraint calls an inverse-dynamics function three
    times per gridpoint).
    """

    def __init__(self, robot: Robot, f_max: np.ndarray, coefficients: _Coefficients | None):
        self._robot = robot
        self._coefficients = coefficients
        F = np.vstack([np.eye(3), -np.eye(3)])
        g = np.concatenate([f_max, f_max])

        self.model_seconds = 0.0  # time in inv_dyn when toppra calls it point by point

        def inv_dyn(eta, eta_d, eta_dd):
            t0 = time.perf_counter()
            out = np.asarray(robot.fn.inverse_dynamics(eta, eta_d, eta_dd)).ravel()
            self.model_seconds += time.perf_counter() - t0
            return out

        super().__init__(
            inv_dyn,
            lambda _q: F,
            lambda _q: g,
            dof=3,
            discretization_scheme=toppra.constraint.DiscretizationType.Interpolation,
        )
        self._F = F
        self._g = g

    def compute_constraint_params(self, path, gridpoints):
        co = self._coefficients
        if co is None or co.a.shape[0] != len(gridpoints):
            return super().compute_constraint_params(path, gridpoints)
        n = len(gridpoints)
        F = np.broadcast_to(self._F, (n, 6, 3)).copy()
        g = np.broadcast_to(self._g, (n, 6)).copy()
        return toppra.constraint.canlinear_colloc_to_interpolate(
            co.a, co.b, co.c, F, g, None, None, gridpoints
        )


class SpeedBoundConstraint(toppra.constraint.LinearConstraint):
    """s_d^2 <= min_i (limit_i / |rate_s_i(s)|)^2: |rate_i| = |rate_s_i| s_d <= limit_i.

    rate_s (N+1, 3): d(rate)/d(s_d) on the gridpoints, J_q eta_s for actuator
    speeds [m] or eta_s for eta_d limits; limit (3,) in the rate's units.
    """

    def __init__(self, rate_s: np.ndarray, limit: np.ndarray, name: str):
        super().__init__()
        self._rate_s = np.asarray(rate_s, dtype=float)
        self._limit = np.asarray(limit, dtype=float)
        self._format_string = f"    {name}: {self._limit.tolist()}\n"
        self.dof = 3

    def compute_constraint_params(self, path, gridpoints):
        if self._rate_s.shape[0] != len(gridpoints):
            raise ValueError("SpeedBoundConstraint: rate_s was computed on other gridpoints")
        with np.errstate(divide="ignore"):
            x_max = np.min((self._limit / np.abs(self._rate_s)) ** 2, axis=1)
        x_max = np.minimum(x_max, 1e12)
        xbound = np.column_stack([np.zeros(len(gridpoints)), x_max])
        return None, None, None, None, None, None, xbound


# --------------------------------------------------------------- the solve
def _gridpoints(gridpoints) -> np.ndarray:
    if np.ndim(gridpoints) == 0:
        n = int(gridpoints)
        if n < 2:
            raise ValueError(f"gridpoints = {n}: need at least 2")
        return np.linspace(0.0, 1.0, n)
    g = np.asarray(gridpoints, dtype=float)
    if g.ndim != 1 or g.size < 2 or g[0] != 0.0 or g[-1] != 1.0 or np.any(np.diff(g) <= 0):
        raise ValueError("gridpoints: an increasing array from 0 to 1, or a count >= 2")
    return g


def _time_law(grid: np.ndarray, s_d: np.ndarray, t: np.ndarray):
    """s, s_d, s_dd at times t under constant s_dd per stage (ParametrizeConstAccel's law)."""
    ds = np.diff(grid)
    x = s_d**2
    u = 0.5 * (x[1:] - x[:-1]) / ds
    t_grid = np.concatenate([[0.0], np.cumsum(2.0 * ds / (s_d[1:] + s_d[:-1]))])
    k = np.clip(np.searchsorted(t_grid, t, side="right") - 1, 0, ds.size - 1)
    tau = t - t_grid[k]
    sd = s_d[k] + u[k] * tau
    s = grid[k] + s_d[k] * tau + 0.5 * u[k] * tau**2
    return np.clip(s, 0.0, 1.0), np.maximum(sd, 0.0), u[k], t_grid


def _failure_message(robot, path, limits, grid, co, status: str, K) -> str:
    parts = [f"toppra found no time parameterization along {path.label or 'the path'} ({status})"]
    if limits.f_max is not None and co is not None:
        usage = np.abs(co.c) / limits.f_max
        k, i = np.unravel_index(np.argmax(usage), usage.shape)
        if usage[k, i] > 1.0:
            parts.append(
                f"f_max is too small to hold the static load: at rest at s = {grid[k]:.4g} "
                f"(eta = ({co.eta[k, 0]:.4g} m, {co.eta[k, 1]:.4g} rad, {co.eta[k, 2]:.4g} rad)) "
                f"actuator {i + 1} needs "
                f"|f{i + 1}| = {abs(co.c[k, i]):.4g} N > f_max = {limits.f_max[i]:.4g} N"
            )
    if K is not None:
        bad = np.flatnonzero(~np.all(np.isfinite(K), axis=1))
        if bad.size:
            parts.append(f"the controllable set is empty from s = {grid[bad.max()]:.4g} back")
    return "; ".join(parts)


def retime(
    robot: Robot,
    path: GeometricPath,
    limits,
    gridpoints=200,
    samples: int | None = None,
    check: bool = True,
    jit: bool = False,
    batch_model: bool = True,
) -> RetimeResult:
    """The time-optimal rest-to-rest motion along path under limits (see module doc).

    robot: the model; path: eta(s), s in [0, 1]; limits: a RetimeLimits or any
    object with f_max [N], q_d_max [m/s], eta_d_max attributes (None: no limit);
    gridpoints: a count (uniform in s) or an increasing array from 0 to 1;
    samples: size of the dense uniform time grid of the result (default
    max(1001, 4 (gridpoints - 1) + 1), so that every stage is sampled); check: raise
    VerificationError if a force or speed exceeds (1 + VERIFY_RTOL) x its limit
    on the dense grid (False: report the usage only); jit: compile the path
    coefficients to C (see path_coefficients); batch_model=False lets toppra's
    own SecondOrderConstraint call the inverse dynamics 3 times per gridpoint
    (for benchmarks: the same result, slower).

    Raises PoseError (the first unreachable or singular pose along the path),
    SolveError (no parameterization: toppra's status and, when that is the
    cause, the static load the force limit cannot hold), VerificationError.
    """
    limits = RetimeLimits.coerce(limits)
    grid = _gridpoints(gridpoints)
    t_check = time.perf_counter()
    dense_s = np.linspace(0.0, 1.0, POSE_CHECK_REFINE * (grid.size - 1) + 1)
    robot.check_poses(path.eta(np.union1d(dense_s, grid)))
    t_check = time.perf_counter() - t_check

    t_start = time.perf_counter()
    co = _Coefficients(robot, path, grid, jit)
    constraints = []
    force = None
    if limits.f_max is not None:
        force = ActuatorForceConstraint(robot, limits.f_max, co if batch_model else None)
        constraints.append(force)
    if limits.q_d_max is not None:
        constraints.append(SpeedBoundConstraint(co.q_s, limits.q_d_max, "actuator speed"))
    if limits.eta_d_max is not None:
        constraints.append(SpeedBoundConstraint(co.eta_s, limits.eta_d_max, "eta_d"))
    tp_path = _ToppraPath(path)
    algo = toppra.algorithm.TOPPRA(
        constraints,
        tp_path,
        gridpoints=grid,
        solver_wrapper="seidel",
        parametrizer="ParametrizeConstAccel",
    )
    s_dd_grid, s_d_grid, _, K = algo.compute_parameterization(0.0, 0.0, return_data=True)
    t_solved = time.perf_counter()
    model_seconds = co.seconds + (force.model_seconds if force is not None else 0.0)
    status = str(algo.problem_data.return_code.name)
    if s_d_grid is None or status != "Ok" or not np.all(np.isfinite(s_d_grid)):
        raise SolveError(_failure_message(robot, path, limits, grid, co, status, K))
    s_d_grid = np.maximum(np.asarray(s_d_grid, dtype=float), 0.0)
    if np.any(s_d_grid[1:-1] <= 0.0):
        k = int(np.flatnonzero(s_d_grid[1:-1] <= 0.0)[0]) + 1
        raise SolveError(
            f"toppra's path velocity is zero inside the path at s = {grid[k]:.4g}: "
            "the motion would stop there (limits too tight for the path's curvature)"
        )

    # The trajectory, by toppra's constant-acceleration parametrizer.
    tv0 = time.perf_counter()
    traj_tp = algo.parametrizer(tp_path, grid, s_d_grid)
    duration = float(traj_tp.duration)
    if samples is None:
        samples = max(1001, 4 * (grid.size - 1) + 1)
    t = np.linspace(0.0, duration, samples)
    eta = np.asarray(traj_tp(t, 0))
    eta_d = np.asarray(traj_tp(t, 1))
    eta_dd = np.asarray(traj_tp(t, 2))
    s, s_d, s_dd, t_grid = _time_law(grid, s_d_grid, t)
    if abs(t_grid[-1] - duration) > 1e-9 * duration:
        raise SolveError(f"time law mismatch: {t_grid[-1]} s vs toppra's {duration} s")

    # Verification by the closed-form model.
    # (The poses were checked above; robot.fn skips Robot's per-sample pose checks.)
    f, q_d, q, P = (np.asarray(v).T for v in _motion_function(robot)(eta.T, eta_d.T, eta_dd.T))
    usage_cols = []
    if limits.f_max is not None:
        usage_cols.append(np.abs(f) / limits.f_max)
    if limits.q_d_max is not None:
        usage_cols.append(np.abs(q_d) / limits.q_d_max)
    if limits.eta_d_max is not None:
        usage_cols.append(np.abs(eta_d) / limits.eta_d_max)
    usage = np.hstack(usage_cols)
    names = limits.names()
    top = np.argmax(usage, axis=1)
    active = np.where(usage[np.arange(t.size), top] >= 1.0 - ACTIVE_RTOL, np.array(names)[top], "")
    extra = {"s": s, "s_d": s_d, "s_dd": s_dd, **motion_columns(P, q, q_d, f)}
    result = RetimeResult(
        duration=duration,
        trajectory=Trajectory(t=t, eta=eta, eta_d=eta_d, eta_dd=eta_dd, extra=extra),
        usage=usage,
        limit_names=names,
        active=active,
        gridpoints=grid,
        s_d_grid=s_d_grid,
        s_dd_grid=np.asarray(s_dd_grid, dtype=float),
        K=np.asarray(K, dtype=float),
        status=status,
        limits=limits,
        path_label=path.label,
        timings={
            "model": model_seconds,
            "toppra": (t_solved - t_start) - model_seconds,
            "verify": time.perf_counter() - tv0,
            "pose_check": t_check,
        },
    )
    if check and result.max_usage > 1.0 + VERIFY_RTOL:
        k, j = np.unravel_index(np.argmax(usage), usage.shape)
        raise VerificationError(
            f"retimed motion exceeds a limit on the dense grid: {names[j]} at t = {t[k]:.4g} s "
            f"uses {usage[k, j]:.5f} x its limit (tolerance {1 + VERIFY_RTOL}); "
            f"increase gridpoints (now {grid.size})"
        )
    return result
