"""Model-predictive tracking of a saved plan: a linear time-varying MPC about the plan.

    mpc = pmplan.control.MPC.from_result(pmplan.load_result("results/paper_min_peak_force"))
    f, info = mpc.step(t, q, q_d)      # every sample_time [s]; f (m,) [N], held until the next

The model is the planner's: the NOC inverse dynamics f = F(eta, eta_d, eta_dd) of the
result's robot, linearized along the plan once, at construction (CasADi Jacobians
mapped over the sample grid; a control step does no symbolic work). On sample k
(t_k = k T_s) the state is the task-space error about the plan x = (eta - eta_ref,
eta_d - eta_d_ref) (2n,), obtained from the measured actuator state (q, q_d) through the
inverse kinematics' Jacobians at t_k (J_q^-1, first order); the input is the actuator
force, held over the sample (zero-order hold):

    x_{k+1} = A_k x_k + B_k (f_k - f_bar_k + d)            (A_k, B_k: ZOH of the
    linearization at t_k + T_s / 2; f_bar_k: the mean of the plan's forces over the sample)

d (m,) [N] is an input-disturbance estimate (payload, friction: what the nominal model
misses), updated from the one-step prediction error of the previous step (gain
``observer_gain``) and held over the horizon; the decision variable is v = f - f_bar + d.
Over ``horizon`` intervals the QP minimizes sum_i x_i' Q_i x_i + v_i' R v_i with the
terminal cost x_N' P x_N of the time-varying LQR along the rest of the plan (a backward
Riccati recursion, precomputed), Q and R from a design bandwidth and damping (per
actuator, the LQR of m_i q_dd = f has the natural frequency 2 pi bandwidth and the
damping ratio damping, m_i the actuator-space mass at the start pose). It is condensed
to a dense QP in the m N forces: force limits |f| <= f_max are simple bounds (exact: the
input is the force), the workspace box on eta and the strokes on q = q_ref + J_q (eta -
eta_ref) are linear rows on the predicted states (from stage ``constraint_start`` on),
softened by one slack per coordinate
(an exact L1 penalty plus a quadratic one, so the QP is always feasible).

Each step solves one QP (real-time iteration: the linearization point is the plan, so the
one QP is the whole iteration): in closed form (the unconstrained minimizer, by a
Cholesky factorization) when that meets every limit; else warm-started from the previous
step's solution shifted by one interval: its active set shifted by one stage, then
primal-dual active-set iterations (KKT solves through the Schur complement) to a verified
optimum; when those do not settle, by DAQP (CasADi's ``conic``; its CasADi 3.8 plugin
starts cold whatever start it is given). The returned command is clipped to f_max
whatever the QP returned, and a step that had to clip says so (``StepInfo.saturated``;
the counts are in ``MPC.stats``). A step's linear algebra is numpy's (``STEP_LINALG``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, cast

import casadi as ca
import numpy as np
import scipy.linalg as sla

from pmplan.model.robot import Robot

if TYPE_CHECKING:
    from pmplan.control.solution import LoadedResult

__all__ = ["MPC", "MPCOptions", "MPCStats", "StepInfo", "actuator_mass"]

#: State constraints are scaled to micrometres / microradians in the QP [1/SI].
ROW_SCALE = 1e6
#: A state-constraint row enters the QP when the plan lies within this fraction of the
#: coordinate's range (box) or stroke of its bound on some stage of the horizon [-].
SCREEN_FRACTION = 0.05
#: Slack penalty of a softened row: per unit of violation, the cost's gradient at an
#: actuator position error of SLACK_L1 [m] on every stage of the horizon (the exact L1
#: term), plus SLACK_L2 [-] times the cost of a position error of the violation's size on
#: every stage (quadratic term).
SLACK_L1 = 1e-3
SLACK_L2 = 1e3
#: Feasibility tolerance of the closed-form path on the scaled rows [um] and bounds [N].
ROW_TOL = 1e-3
BOUND_TOL = 1e-6
#: The QP solver (CasADi conic plugin) and its accepted violation of a bound or row
#: [N, um] (DAQP works to 1e-6; ill-conditioned steps reach 1e-4).
QP_SOLVER = "daqp"
QP_TOL = 1e-3
#: The warm start's active set: a bound or row within ACTIVE_TOL [N, um] is active; a
#: multiplier of the wrong sign beyond KKT_TOL times the gradient's size rejects it.
ACTIVE_TOL = 1e-7
KKT_TOL = 1e-9
#: The warm start's primal-dual active-set iterations before DAQP takes over [-], and the
#: most rows it holds (more: DAQP; keeps its matrix products small).
WARM_ITERATIONS = 4
WARM_MAX_ROWS = 40
#: A control step's linear algebra is numpy's (np.linalg), its matrix products small:
#: on a loaded machine SciPy's LAPACK calls with a matrix right-hand side (cho_solve)
#: and products above OpenBLAS's threading threshold (about 2.6e5 multiply-adds) spun
#: for up to 30 ms now and then, waiting for OpenBLAS's second thread (measured).
STEP_LINALG = "numpy"
#: The QP's rows are padded to a multiple of this (one solver per padded size) [-].
ROW_BLOCK = 16


@dataclass(frozen=True)
class MPCOptions:
    """The MPC's design (SI units).

    horizon: intervals N of the prediction [-] (20); sample_time T_s [s] (1e-3: a 1 kHz
    loop); bandwidth [Hz] and damping [-] (>= 1/sqrt(2)) of the design LQR per actuator,
    which set the weights: position error 1 per m^2, velocity error
    (4 damping^2 - 2) / omega^2 per (m/s)^2, force 1 / (m_i^2 omega^4) per N^2 (omega = 2 pi
    bandwidth [rad/s], m_i [kg] the actuator-space mass at the start pose);
    f_max [N] (scalar or (m,)): the drives' force limit (None: no force limit);
    eta_lower, eta_upper (n,) [SI]: the workspace box (None: the robot file's);
    q_lower, q_upper (m,) [m]: the strokes (None: the robot file's, if it has any);
    box, strokes: enforce them (soft rows) on the predicted states from stage
    constraint_start [-] on (1: every stage; the default 2 leaves out the next sample's
    position, which the force can hardly move (by T_s^2 / 2 per kg): a row on it turns a
    tiny prediction error at a bound into a force spike; a later start lets the state
    stay out of the box by what the free stages allow); observer_gain [-] in [0, 1]: the share of
    the one-step prediction error (as an input force, least squares) added to the
    disturbance estimate per step (0: no estimate, the MPC is then not offset-free);
    closed_form: try the unconstrained minimizer first (the QP solver only when it breaks
    a limit).
    """

    horizon: int = 20
    sample_time: float = 1e-3
    bandwidth: float = 40.0
    damping: float = 1.0
    f_max: float | tuple[float, ...] | None = None
    eta_lower: tuple[float, ...] | None = None
    eta_upper: tuple[float, ...] | None = None
    q_lower: tuple[float, ...] | None = None
    q_upper: tuple[float, ...] | None = None
    box: bool = True
    strokes: bool = True
    constraint_start: int = 2
    observer_gain: float = 0.5
    closed_form: bool = True

    def __post_init__(self) -> None:
        if not (isinstance(self.horizon, int) and self.horizon >= 1):
            raise ValueError(f"MPCOptions.horizon: {self.horizon!r} must be an integer >= 1")
        for name in ("sample_time", "bandwidth"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"MPCOptions.{name}: {v!r} must be > 0")
        if not (isinstance(self.constraint_start, int) and 1 <= self.constraint_start):
            raise ValueError(f"MPCOptions.constraint_start: {self.constraint_start!r} must be >= 1")
        if self.constraint_start > self.horizon:
            raise ValueError(
                f"MPCOptions.constraint_start {self.constraint_start} exceeds the horizon "
                f"{self.horizon}"
            )
        if not self.damping >= 2**-0.5:
            raise ValueError(f"MPCOptions.damping: {self.damping!r} must be >= 1/sqrt(2)")
        if not 0.0 <= self.observer_gain <= 1.0:
            raise ValueError(f"MPCOptions.observer_gain: {self.observer_gain!r} not in [0, 1]")
        if self.f_max is not None and not np.all(np.asarray(self.f_max, float) > 0):
            raise ValueError(f"MPCOptions.f_max: {self.f_max!r} must be > 0")


@dataclass(frozen=True)
class StepInfo:
    """One control step: k the sample index; path "closed_form" (the unconstrained
    minimizer met every limit), "warm" (the constrained QP solved from the previous
    step's active set shifted by one stage: primal-dual active-set iterations to a
    verified optimum) or "qp" (the constrained QP by DAQP, when those do not settle);
    qp_status "solved" (the warm start, or DAQP's solution checked against the bounds and
    rows to QP_TOL), "inaccurate" (DAQP's breaks one by more: used, and clipped),
    "failed" (not finite: the shifted previous solution used instead), "" on the
    closed-form path; saturated: the returned command was clipped to f_max (the QP's
    command broke the limit by more than BOUND_TOL); slack: the largest softened
    violation of the box or a stroke in the QP's prediction [SI] (0: none); solve_time
    [s]: the whole call's wall-clock time (time.perf_counter); cpu_time [s]: its thread's
    CPU time (time.thread_time: without the time the thread waited for the core on a
    loaded machine)."""

    k: int
    path: str
    qp_status: str
    saturated: bool
    slack: float
    solve_time: float
    cpu_time: float


@dataclass
class MPCStats:
    """Counts over the steps so far: steps, by path (closed_form, warm, qp: see StepInfo),
    qp_failed (a DAQP solve whose status was not "solved"), saturated,
    softened (steps whose prediction needed a slack); step_times, cpu_times [s] per step
    (StepInfo.solve_time, cpu_time)."""

    steps: int = 0
    closed_form: int = 0
    warm: int = 0
    qp: int = 0
    qp_failed: int = 0
    saturated: int = 0
    softened: int = 0
    step_times: list[float] = field(default_factory=list)
    cpu_times: list[float] = field(default_factory=list)

    def percentiles(self, cpu: bool = False) -> dict[str, float]:
        """p50, p99, max of the step time [s] (cpu: of the CPU time; nan without steps)."""
        t = np.asarray(self.cpu_times if cpu else self.step_times)
        if not t.size:
            return {"p50": float("nan"), "p99": float("nan"), "max": float("nan")}
        return {
            "p50": float(np.percentile(t, 50)),
            "p99": float(np.percentile(t, 99)),
            "max": float(t.max()),
        }


#: The plan's state at times t (k,) [s]: eta, eta_d, eta_dd (k, n) each [SI].
Reference = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def _linearization(robot: Robot) -> ca.Function:
    """(eta, eta_d, eta_dd) -> f, df/deta, df/deta_d, df/deta_dd, q, q_d, J_q, dq_d/deta."""
    n = robot.mechanism.n
    e, ed, edd = (ca.SX.sym(s, n) for s in ("eta", "eta_d", "eta_dd"))
    f = robot.fn.inverse_dynamics(eta=e, eta_d=ed, eta_dd=edd)["f"]
    J = robot.fn.maps(eta=e, eta_d=ed)["J_q"]
    q = robot.fn.ik(eta=e)["q"]
    qd = ca.mtimes(J, ed)
    outs = [f, ca.jacobian(f, e), ca.jacobian(f, ed), ca.jacobian(f, edd), q, qd, J]
    outs.append(ca.jacobian(qd, e))
    return ca.Function("mpc_linearization", [e, ed, edd], outs)


def actuator_mass(F_edd: np.ndarray, J: np.ndarray) -> np.ndarray:
    """The diagonal of the actuator-space mass matrix df/dq_dd = (df/deta_dd) J_q^-1 (m,)
    [kg] (F_edd (m, n) [N per SI/s^2], J (m, n) [m per SI])."""
    return np.diag(F_edd @ np.linalg.inv(J))


class MPC:
    """Linear time-varying MPC along a plan (module doc). Construct with ``from_result``
    or with the robot, the plan's state as a function of time, its duration [s] and the
    options; then call ``step`` once per sample_time.

    Attributes (K + N + 1 samples t_k = k T_s, the plan held at rest at its end pose past
    its duration): t (K',) [s]; eta_ref (K', n), q_ref, q_d_ref (K', m); f_bar (K', m) [N];
    A (K', 2n, 2n), B (K', 2n, m); T, Tinv (K', 2n, 2n): x = Tinv (q - q_ref, q_d -
    q_d_ref); f_max (m,) [N] or None; d_hat (m,) [N]: the disturbance estimate; v (N m,)
    [N]: the last step's solution over the horizon (f_i = v_i + f_bar_i - d_hat); stats
    (MPCStats).
    """

    def __init__(
        self, robot: Robot, reference: Reference, duration: float,
        options: MPCOptions | None = None,
    ) -> None:  # fmt: skip
        self.robot = robot
        self.options = o = options or MPCOptions()
        n, m = robot.mechanism.n, robot.mechanism.m
        if n != m:
            raise ValueError(f"{robot.mechanism.title}: MPC needs m = n actuators (m {m}, n {n})")
        self.n, self.m, self.N = n, m, o.horizon
        self.duration = float(duration)
        Ts = o.sample_time
        self.K = int(np.ceil(self.duration / Ts - 1e-9))  # last sample on or after T
        total = self.K + self.N + 2
        self.t = Ts * np.arange(total)
        self._precompute(reference)
        self._weights()
        self._limits()
        self._riccati()
        self.stats = MPCStats()
        self._diag = np.diag_indices(self.N * m)
        self._R_bar = np.tile(np.diag(self.R), self.N)
        self._f_max_bar = None if self.f_max is None else np.tile(self.f_max, self.N)
        self._solvers: dict[int, _QPSolver] = {}
        if self.n_soft:  # the QP sizes the plan's screening needs, built before the loop
            i0 = o.constraint_start - 1
            for k in range(self.K + 1):
                self._solver(int(self.near[k + 1 + i0 : k + self.N + 1].sum()))
        self.reset()

    @classmethod
    def from_result(cls, result: LoadedResult, options: MPCOptions | None = None) -> MPC:
        """The MPC along a loaded result's plan (``pmplan.load_result``)."""
        return cls(result.robot, result.polynomial.state, result.duration, options)

    # -- construction ------------------------------------------------------------------
    def _reference_at(
        self, reference: Reference, t: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The plan's state at t (k,) [s], at rest at its end pose past the duration."""
        inside = t <= self.duration
        e, ed, edd = (np.asarray(a, float) for a in reference(np.minimum(t, self.duration)))
        ed, edd = ed.copy(), edd.copy()
        ed[~inside] = 0.0
        edd[~inside] = 0.0
        return e, ed, edd

    def _precompute(self, reference: Reference) -> None:
        """The linearization along the sample grid, its ZOH discretization, f_bar."""
        n, m, Ts = self.n, self.m, self.options.sample_time
        lin = _linearization(self.robot)
        k = self.t.size
        # samples, midpoints, sample ends: t_k, t_k + Ts/2, t_k + Ts
        grid = np.concatenate([self.t, self.t + 0.5 * Ts, self.t + Ts])
        e, ed, edd = self._reference_at(reference, grid)
        outs = [np.asarray(v) for v in lin.map(grid.size)(e.T, ed.T, edd.T)]
        f, Fe, Fed, Fedd, q, qd, J, Jve = outs

        def blocks(a: np.ndarray, rows: int) -> np.ndarray:  # (rows, cols * P) -> (P, rows, cols)
            return a.reshape(rows, grid.size, -1).transpose(1, 0, 2)

        f = f.T
        Fe, Fed, Fedd = blocks(Fe, m), blocks(Fed, m), blocks(Fedd, m)
        J, Jve = blocks(J, m), blocks(Jve, m)
        s, mid, end = slice(0, k), slice(k, 2 * k), slice(2 * k, 3 * k)
        self.eta_ref = e[s]
        self.q_ref = q.T[s]
        self.q_d_ref = qd.T[s]
        # mean force over [t_k, t_k + Ts] (Simpson: exact for a cubic in t)
        self.f_bar = (f[s] + 4.0 * f[mid] + f[end]) / 6.0
        # continuous linearization at the midpoints, ZOH over Ts (expm of the block matrix)
        Finv = np.linalg.inv(Fedd[mid])
        Ac = np.zeros((k, 2 * n, 2 * n))
        Ac[:, :n, n:] = np.eye(n)
        Ac[:, n:, :n] = -Finv @ Fe[mid]
        Ac[:, n:, n:] = -Finv @ Fed[mid]
        Bc = np.zeros((k, 2 * n, m))
        Bc[:, n:, :] = Finv
        big = np.zeros((k, 2 * n + m, 2 * n + m))  # [A B; 0 0] Ts: state (2n), force (m)
        big[:, : 2 * n, : 2 * n] = Ac * Ts
        big[:, : 2 * n, 2 * n :] = Bc * Ts
        E = sla.expm(big)
        self.A = np.ascontiguousarray(E[:, : 2 * n, : 2 * n])
        self.B = np.ascontiguousarray(E[:, : 2 * n, 2 * n :])
        # measurement map (dq, dq_d) -> x = (de, de_d) at the samples, and its inverse T
        Ji = np.linalg.inv(J[s])
        Tm = np.zeros((k, 2 * m, 2 * n))
        Tm[:, :m, :n] = J[s]
        Tm[:, m:, :n] = Jve[s]
        Tm[:, m:, n:] = J[s]
        self.T = Tm
        Tinv = np.zeros((k, 2 * n, 2 * m))
        Tinv[:, :n, :m] = Ji
        Tinv[:, n:, :m] = -Ji @ Jve[s] @ Ji
        Tinv[:, n:, m:] = Ji
        self.Tinv = Tinv
        self.J = np.ascontiguousarray(J[s])
        self.mass = actuator_mass(Fedd[0], J[0])
        # the observer's least-squares map from a state error to an input force
        self.B_pinv = np.linalg.pinv(self.B)

    def _weights(self) -> None:
        """Q_k (in eta's error, from the actuator-space weights), R, and the scale."""
        o, m = self.options, self.m
        w = 2.0 * np.pi * o.bandwidth
        qv = (4.0 * o.damping**2 - 2.0) / w**2
        Wq = np.diag(np.concatenate([np.ones(m), np.full(m, qv)]))
        R = np.diag(1.0 / (self.mass**2 * w**4))
        self.scale = 1.0 / float(np.min(np.diag(R)))  # the QP's objective scale: R ~ 1
        self.Q = np.einsum("kji,jl,klm->kim", self.T, Wq * self.scale, self.T)
        self.R = R * self.scale
        self.position_weight = self.scale  # per m^2 of actuator position error, scaled

    def _limits(self) -> None:
        """f_max (m,) and the soft rows: C (rows of eta's error) and their bounds."""
        o, n, m = self.options, self.n, self.m
        p = self.robot.params
        self.f_max = None if o.f_max is None else np.broadcast_to(np.asarray(o.f_max, float), (m,))
        rows: list[tuple[str, int]] = []  # (kind, index): "eta" i or "q" i
        lo: list[np.ndarray] = []
        hi: list[np.ndarray] = []
        span: list[float] = []
        if o.box:
            ws = getattr(p, "workspace", None)
            box_lo = o.eta_lower if o.eta_lower is not None else getattr(ws, "lower", None)
            box_hi = o.eta_upper if o.eta_upper is not None else getattr(ws, "upper", None)
            if box_lo is None or box_hi is None:
                raise ValueError(f"{p.name}: no workspace box; give MPCOptions.eta_lower, upper")
            e_lo, e_hi = np.asarray(box_lo, float), np.asarray(box_hi, float)
            for i in range(n):
                rows.append(("eta", i))
                lo.append(np.full(self.t.size, e_lo[i]) - self.eta_ref[:, i])
                hi.append(np.full(self.t.size, e_hi[i]) - self.eta_ref[:, i])
                span.append(float(e_hi[i] - e_lo[i]))
        strokes = getattr(p, "strokes", None)
        q_lo = o.q_lower if o.q_lower is not None else (None if strokes is None else strokes[0])
        q_hi = o.q_upper if o.q_upper is not None else (None if strokes is None else strokes[1])
        if o.strokes and q_lo is not None and q_hi is not None:
            ql = np.broadcast_to(np.asarray(q_lo, float), (m,))
            qh = np.broadcast_to(np.asarray(q_hi, float), (m,))
            for i in range(m):
                rows.append(("q", i))
                lo.append(ql[i] - self.q_ref[:, i])
                hi.append(qh[i] - self.q_ref[:, i])
                span.append(float(qh[i] - ql[i]))
        self.rows = rows
        self.n_soft = len(rows)
        k = self.t.size
        # C_k (k, rows, 2n) on x: the eta rows pick de_i, the q rows J_q de
        C = np.zeros((k, len(rows), 2 * n))
        for r, (kind, i) in enumerate(rows):
            if kind == "eta":
                C[:, r, i] = 1.0
            else:
                C[:, r, :n] = self.J[:, i, :]
        self.C = C * ROW_SCALE
        self.row_lo = np.array(lo).T * ROW_SCALE if rows else np.zeros((k, 0))
        self.row_hi = np.array(hi).T * ROW_SCALE if rows else np.zeros((k, 0))
        margin = SCREEN_FRACTION * np.array(span) * ROW_SCALE
        # near[k, r, side]: the plan at sample k is within the margin of row r's bound
        self.near = np.stack([self.row_lo > -margin, self.row_hi < margin], axis=-1)

    def _riccati(self) -> None:
        """P_k: the TV-LQR cost-to-go along the plan (DARE at the end pose at rest)."""
        A, B, Q, R = self.A, self.B, self.Q, self.R
        k = self.t.size
        P = np.empty_like(Q)
        P[-1] = sla.solve_discrete_are(A[-1], B[-1], Q[-1], R)
        for j in range(k - 2, -1, -1):
            Pn = P[j + 1]
            BtP = B[j].T @ Pn
            G = np.linalg.solve(R + BtP @ B[j], BtP @ A[j])
            Pj = Q[j] + A[j].T @ Pn @ (A[j] - B[j] @ G)
            P[j] = 0.5 * (Pj + Pj.T)
        self.P = P

    # -- the loop -----------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the previous step (disturbance estimate, warm start); stats are kept."""
        self.d_hat = np.zeros(self.m)
        self.v = np.zeros(self.N * self.m)
        self._prev: tuple[int, np.ndarray, np.ndarray] | None = None  # (k, x, f applied)
        self._v_prev = np.zeros(self.N * self.m)
        # the previous QP solution's active set: bounds at lower, upper; rows (stage, row, side)
        self._active_prev: tuple[np.ndarray, np.ndarray, set[tuple[int, ...]]] | None = None

    def sample(self, t: float) -> int:
        """The sample index k of time t [s] (nearest t_k; past the grid: the last)."""
        k = int(round(t / self.options.sample_time))
        return min(max(k, 0), self.K)

    def step(self, t: float, q: np.ndarray, q_d: np.ndarray) -> tuple[np.ndarray, StepInfo]:
        """The force command (m,) [N] to hold from t [s] (a sample time) for the measured
        actuator coordinates q (m,) [m] and rates q_d (m,) [m/s]; and the step's info."""
        t0, c0 = time.perf_counter(), time.thread_time()
        o, m = self.options, self.m
        k = self.sample(t)
        dq = np.concatenate([np.asarray(q, float) - self.q_ref[k],
                             np.asarray(q_d, float) - self.q_d_ref[k]])  # fmt: skip
        x0 = self.Tinv[k] @ dq
        prev = self._prev
        if prev is not None and prev[0] == k - 1 and o.observer_gain > 0:
            kp, xp, fp = prev
            pred = self.A[kp] @ xp + self.B[kp] @ (fp - self.f_bar[kp] + self.d_hat)
            self.d_hat = self.d_hat + o.observer_gain * (self.B_pinv[kp] @ (x0 - pred))
        Gam, free, H, g = self.condense(k, x0)
        fb, lbv, ubv = self.force_bounds(k)
        v = None
        path, status, slack = "closed_form", "", 0.0
        if o.closed_form:
            v = -np.linalg.solve(H, g)  # numpy's LAPACK: see STEP_LINALG
            if not self._feasible(k, v, lbv, ubv, Gam, free):
                v = None
        if v is None:
            v, path, status, slack = self._qp(k, H, g, Gam, free, lbv, ubv)
        else:  # nothing active: a next QP starts its iterations from the empty set
            nz = self.N * m + self.n_soft
            self._active_prev = (np.zeros(nz, bool), np.zeros(nz, bool), set())
        f = v[:m] + fb[:m]
        saturated = False
        if self.f_max is not None:
            fc = np.clip(f, -self.f_max, self.f_max)
            saturated = bool(np.any(np.abs(fc - f) > BOUND_TOL))
            f = fc
        self._prev = (k, x0, f)
        self.v = v
        self._v_prev = np.concatenate([v[m:], v[-m:]])
        dt, dc = time.perf_counter() - t0, time.thread_time() - c0
        st = self.stats
        st.steps += 1
        st.closed_form += path == "closed_form"
        st.warm += path == "warm"
        st.qp += path == "qp"
        st.qp_failed += path == "qp" and status != "solved"
        st.saturated += saturated
        st.softened += slack > 0
        st.step_times.append(dt)
        st.cpu_times.append(dc)
        return f, StepInfo(k, path, status, saturated, slack, dt, dc)

    def condense(
        self, k: int, x0: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The horizon's QP at sample k from the state x0 (2n,) (module doc): Gamma (N, 2n,
        N m) and free (N 2n,) of the prediction X_{i+1} = free_i + Gamma_i v (i = 0..N-1),
        and the objective's Hessian H (N m, N m) and gradient g (N m,) at v = 0 (scaled:
        ``scale`` times the cost)."""
        n, m, N = self.n, self.m, self.N
        A, B = self.A[k : k + N], self.B[k : k + N]
        Gam = np.zeros((N, 2 * n, N * m))
        Phi = np.empty((N, 2 * n, 2 * n))
        Gp = np.zeros((2 * n, N * m))
        Pp = np.eye(2 * n)
        for i in range(N):
            Gp = A[i] @ Gp
            Gp[:, i * m : (i + 1) * m] = B[i]
            Pp = A[i] @ Pp
            Gam[i] = Gp
            Phi[i] = Pp
        W = self.Q[k + 1 : k + N + 1].copy()
        W[-1] = self.P[k + N]
        G2 = Gam.reshape(N * 2 * n, N * m)
        WG = np.einsum("nij,njk->nik", W, Gam).reshape(N * 2 * n, N * m)
        free = (Phi @ x0).reshape(-1)
        H = G2.T @ WG
        H[self._diag] += self._R_bar
        g = WG.T @ free
        return Gam, free, H, g

    def force_bounds(self, k: int) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """fb (N m,) [N]: f = v + fb over the horizon from sample k (f_bar - d), and the
        bounds of v (N m,) each [N] from f_max (None without a force limit)."""
        fb = (self.f_bar[k : k + self.N] - self.d_hat).reshape(-1)
        if self._f_max_bar is None:
            return fb, None, None
        return fb, -self._f_max_bar - fb, self._f_max_bar - fb

    # -- the constrained path --------------------------------------------------------
    def _screened(self, k: int, r: np.ndarray | None) -> np.ndarray:
        """(stage, row, side) triples (3 columns; side 0 lower, 1 upper) of the soft rows in
        the QP at sample k, from stage constraint_start on: the plan near that bound
        (``SCREEN_FRACTION``) at stage i + 1, and those the prediction r (N, rows) (of the
        shifted previous solution) breaks."""
        N = self.N
        mask = self.near[k + 1 : k + N + 1].copy()  # (N, rows, 2)
        if r is not None:
            mask[..., 0] |= r < self.row_lo[k + 1 : k + N + 1] - ROW_TOL
            mask[..., 1] |= r > self.row_hi[k + 1 : k + N + 1] + ROW_TOL
        mask[: self.options.constraint_start - 1] = False
        return np.argwhere(mask)

    def _row_values(self, k: int, Gam: np.ndarray, free: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The scaled soft rows' values (N, rows) of the prediction for v."""
        N, n = self.N, self.n
        X = (free + Gam.reshape(N * 2 * n, -1) @ v).reshape(N, 2 * n)
        return np.einsum("nrj,nj->nr", self.C[k + 1 : k + N + 1], X)

    def _feasible(
        self, k: int, v: np.ndarray, lbv: np.ndarray | None, ubv: np.ndarray | None,
        Gam: np.ndarray, free: np.ndarray,
    ) -> bool:  # fmt: skip
        """Whether v meets the force bounds and every soft row (unsoftened) on the horizon."""
        if lbv is not None and ubv is not None:
            if np.any(v < lbv - BOUND_TOL) or np.any(v > ubv + BOUND_TOL):
                return False
        if self.n_soft:
            i0 = self.options.constraint_start - 1
            r = self._row_values(k, Gam, free, v)[i0:]
            lo = self.row_lo[k + 1 + i0 : k + self.N + 1]
            hi = self.row_hi[k + 1 + i0 : k + self.N + 1]
            if np.any(r < lo - ROW_TOL) or np.any(r > hi + ROW_TOL):
                return False
        return True

    def _solver(self, rows: int) -> _QPSolver:
        """The QP solver for ``rows`` rows (padded to a multiple of ROW_BLOCK; cached)."""
        size = ROW_BLOCK * max(1, -(-rows // ROW_BLOCK))
        s = self._solvers.get(size)
        if s is None:
            s = self._solvers[size] = _QPSolver(self.N * self.m + self.n_soft, size)
        return s

    def _qp(
        self, k: int, H: np.ndarray, g: np.ndarray, Gam: np.ndarray, free: np.ndarray,
        lbv: np.ndarray | None, ubv: np.ndarray | None,
    ) -> tuple[np.ndarray, str, str, float]:  # fmt: skip
        """The soft-constrained QP in z = (v (N m,) [N], slacks (rows,) >= 0 [um]): v, the
        path ("warm" or "qp"), the status, the largest slack [SI]."""
        N, n, m, ns = self.N, self.n, self.m, self.n_soft
        nv = N * m
        nz = nv + ns
        r = self._row_values(k, Gam, free, self._v_prev) if ns else None
        trip = self._screened(k, r) if ns else np.zeros((0, 3), int)
        nr = len(trip)
        qp = self._solver(nr)
        h = np.zeros((nz, nz))
        h[:nv, :nv] = H
        w = self.position_weight * N / ROW_SCALE**2  # a position error per um^2, N stages
        h[nv:, nv:] = 2.0 * SLACK_L2 * w * np.eye(ns)
        a = np.zeros((qp.rows, nz))
        lba = np.full(qp.rows, -np.inf)
        uba = np.full(qp.rows, np.inf)
        if nr:
            st, rw, side = trip[:, 0], trip[:, 1], trip[:, 2]
            c = self.C[k + 1 + st, rw]  # (nr, 2n)
            a[:nr, :nv] = np.einsum("rj,rjv->rv", c, Gam[st])
            base = np.einsum("rj,rj->r", c, free.reshape(N, 2 * n)[st])
            lo = side == 0
            # lower side: c x + s >= lo; upper side: c x - s <= hi
            a[np.arange(nr), nv + rw] = np.where(lo, 1.0, -1.0)
            lba[:nr] = np.where(lo, self.row_lo[k + 1 + st, rw] - base, -np.inf)
            uba[:nr] = np.where(lo, np.inf, self.row_hi[k + 1 + st, rw] - base)
        lbz = np.concatenate([lbv if lbv is not None else np.full(nv, -np.inf), np.zeros(ns)])
        ubz = np.concatenate([ubv if ubv is not None else np.full(nv, np.inf), np.full(ns, np.inf)])
        gz = np.concatenate([g, 2.0 * SLACK_L1 * ROW_SCALE * w * np.ones(ns)])
        # warm start: the active set of the previous solution, shifted by one stage, then
        # primal-dual active-set iterations to a verified optimum; DAQP (cold) if they fail
        keys = [tuple(t) for t in trip.tolist()]
        guess = self._shifted_active(keys, nv, ns)
        found = None
        if guess is not None:
            found = _solve_on_active_set(h, gz, a[:nr], lba[:nr], uba[:nr], lbz, ubz, *guess)
        path, status = "warm", "solved"
        if found is not None:
            z, at_lo, at_hi, rows_on = found
        else:
            path = "qp"
            z, lam_x, lam_a, status = qp.solve(h, gz, a, lba, uba, lbz, ubz)
            if status == "failed":
                self._active_prev = None
                return self._v_prev.copy(), path, status, 0.0
            # DAQP's working set: the nonzero multipliers (CasADi's signs: < 0 at a lower
            # bound, > 0 at an upper one)
            at_lo, at_hi, rows_on = lam_x < 0.0, lam_x > 0.0, lam_a[:nr] != 0.0
        # the active set, for the next step's warm start
        self._active_prev = (at_lo.copy(), at_hi.copy(), {keys[j] for j in np.flatnonzero(rows_on)})
        slack = float(z[nv:].max() / ROW_SCALE) if ns else 0.0
        return z[:nv].copy(), path, status, max(slack, 0.0)

    def _shifted_active(
        self, keys: list[tuple[int, ...]], nv: int, ns: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The previous step's active set shifted by one stage onto this QP: bounds at
        their lower and upper values (nv + ns,) each, rows on their bound (rows,); None
        without a previous QP solution."""
        prev = self._active_prev
        if prev is None:
            return None
        lo, hi, rows = prev
        m = self.m
        out = []
        for b in (lo, hi):
            s = np.empty(nv + ns, bool)
            s[: nv - m] = b[m:nv]
            s[nv - m : nv] = b[nv - m : nv]
            s[nv:] = b[nv:]
            out.append(s)
        act = np.array([(st + 1, r, side) in rows for st, r, side in keys], bool)
        return out[0], out[1], act


def _solve_on_active_set(
    h: np.ndarray, g: np.ndarray, a: np.ndarray, lba: np.ndarray, uba: np.ndarray,
    lbz: np.ndarray, ubz: np.ndarray, at_lo: np.ndarray, at_hi: np.ndarray, rows: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:  # fmt: skip
    """The QP's optimum from a guessed active set (primal-dual active-set iterations): hold
    the bounds at_lo, at_hi (nz,) and the rows (each has one finite side) as equalities
    C z = d, solve the KKT system (by h^-1 and the Schur complement C h^-1 C'), then
    free the ones whose multiplier has the wrong sign (beyond KKT_TOL
    relative to the gradient) and hold the bounds and rows the solution breaks (beyond
    ACTIVE_TOL); at most WARM_ITERATIONS solves. Returns (z, the bounds at lower, upper and
    the rows of the final active set) once nothing changes, else None."""
    at_lo, at_hi, rows = at_lo.copy(), at_hi.copy(), rows.copy()
    nz = len(g)
    lower_side = np.isfinite(lba)
    b_all = np.where(lower_side, lba, uba)
    tol = KKT_TOL * max(1.0, float(np.abs(g).max()))
    try:
        h_inv = np.linalg.inv(h)  # numpy's LAPACK: see STEP_LINALG
    except np.linalg.LinAlgError:
        return None
    z0 = -h_inv @ g
    for _ in range(WARM_ITERATIONS):
        fixed = at_lo | at_hi
        idx = np.flatnonzero(fixed)
        nb, nr = len(idx), int(rows.sum())
        if nr > WARM_MAX_ROWS:
            return None
        # C = [E; A_r] (E: the fixed bounds' unit rows): S = C h^-1 C' by indexing h^-1
        # for the bounds (no matrix product over them), products only with the rows
        A_r = a[rows]
        Hb = h_inv[:, idx]  # h^-1 E'
        Yr = h_inv @ A_r.T  # h^-1 A_r'
        S = np.empty((nb + nr, nb + nr))
        S[:nb, :nb] = Hb[idx]
        S[:nb, nb:] = Yr[idx]
        S[nb:, :nb] = Yr[idx].T
        S[nb:, nb:] = A_r @ Yr
        d = np.concatenate([np.where(at_lo[idx], lbz[idx], ubz[idx]) - z0[idx],
                            b_all[rows] - A_r @ z0])  # fmt: skip
        if nb + nr:
            try:
                mu = np.linalg.solve(S, d)
            except np.linalg.LinAlgError:
                return None
            z = z0 + Hb @ mu[:nb] + Yr @ mu[nb:]
        else:
            z, mu = z0.copy(), np.zeros(0)
        # h z + g = C' mu: mu >= 0 on a lower bound or side, <= 0 on an upper one
        mu_b = np.zeros(nz)
        mu_b[idx] = mu[:nb]
        mu_r = np.zeros(len(rows))
        mu_r[rows] = mu[nb:]
        drop_r = rows & np.where(lower_side, mu_r < -tol, mu_r > tol)
        drop_lo, drop_hi = at_lo & (mu_b < -tol), at_hi & (mu_b > tol)
        az = a @ z
        add_r = ~rows & ((az < lba - ACTIVE_TOL) | (az > uba + ACTIVE_TOL))
        add_lo, add_hi = ~fixed & (z < lbz - ACTIVE_TOL), ~fixed & (z > ubz + ACTIVE_TOL)
        if not (drop_r.any() or drop_lo.any() or drop_hi.any() or add_r.any()
                or add_lo.any() or add_hi.any()):  # fmt: skip
            z[at_lo] = lbz[at_lo]  # exactly on the bounds
            z[at_hi] = ubz[at_hi]
            return z, at_lo, at_hi, rows
        rows = (rows & ~drop_r) | add_r
        at_lo = (at_lo & ~drop_lo) | add_lo
        at_hi = (at_hi & ~drop_hi) | add_hi
    return None


class _QPSolver:
    """DAQP (CasADi's conic) on a dense QP of nz variables and ``rows`` rows, called
    through a CasADi buffer on one flat array (no per-call conversion of the matrices):
    min 1/2 z' h z + g' z, lba <= a z <= uba, lbz <= z <= ubz (from a cold start:
    CasADi 3.8's DAQP plugin leaves x0, lam_x0, lam_a0 unused, measured: the same time
    with and without them)."""

    def __init__(self, nz: int, rows: int) -> None:
        self.nz, self.rows = nz, rows
        conic = ca.conic(
            f"mpc_qp_{rows}", QP_SOLVER,
            {"h": ca.Sparsity.dense(nz, nz), "a": ca.Sparsity.dense(rows, nz)},
            {"error_on_fail": False},
        )  # fmt: skip
        sizes = [nz * nz, nz, rows * nz, rows, rows, nz, nz]
        self._offsets = np.concatenate([[0], np.cumsum(sizes)])
        p = ca.MX.sym("p", int(self._offsets[-1]))
        bounds = zip(self._offsets[:-1], self._offsets[1:], strict=True)
        part = [p[int(a) : int(b)] for a, b in bounds]
        sol = conic(
            h=ca.reshape(part[0], nz, nz), g=part[1], a=ca.reshape(part[2], rows, nz),
            lba=part[3], uba=part[4], lbx=part[5], ubx=part[6],
        )  # fmt: skip
        self._conic = conic
        self._fn = ca.Function(f"mpc_qp_call_{rows}", [p], [sol["x"], sol["lam_x"], sol["lam_a"]])
        self._arg = np.zeros(int(self._offsets[-1]))
        self._x, self._lam_x, self._lam_a = np.zeros(nz), np.zeros(nz), np.zeros(rows)
        self._buf, self._eval = self._fn.buffer()
        # the SWIG typemap takes the buffer alone (its size from the buffer; the stub
        # declares a size argument that the wrapper refuses)
        buf = cast(Any, self._buf)
        buf.set_arg(0, self._arg.data)
        for i, out in enumerate((self._x, self._lam_x, self._lam_a)):
            buf.set_res(i, out.data)

    def solve(self, *blocks: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
        """(z, lam_x, lam_a, status) for h, g, a, lba, uba, lbz, ubz;
        status "solved" if z is finite and meets the bounds and rows (QP_TOL),
        "inaccurate" if finite but not, "failed" if not finite (a buffer call reports no
        solver status: the solution is checked here)."""
        o = self._offsets
        for i, b in enumerate(blocks):
            self._arg[o[i] : o[i + 1]] = b.ravel(order="F") if b.ndim == 2 else b
        self._eval()
        _, _, a, lba, uba, lbz, ubz = blocks[:7]
        z = self._x
        if not np.all(np.isfinite(z)):
            return z, self._lam_x, self._lam_a, "failed"
        az = a @ z
        ok = bool(
            np.all(z >= lbz - QP_TOL) and np.all(z <= ubz + QP_TOL)
            and np.all(az >= lba - QP_TOL) and np.all(az <= uba + QP_TOL)
        )  # fmt: skip
        return z, self._lam_x, self._lam_a, "solved" if ok else "inaccurate"
