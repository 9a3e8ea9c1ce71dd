"""Closed-loop tracking of a planned motion in the Exudyn multibody engine.

    runs = compare(pmplan.load_result("results/paper_min_peak_force"), TrackingOptions())
    runs["ff_pd"].q_error_max, runs["pd"].q_error_max

The plant is the engine's model of the cross-check (``pmplan.crosscheck``: the declared
bodies and joints of the result's robot file, the actuated bodies free and loaded along
their rails), optionally mismatched (``Mismatch``: payload, rail friction, a force
limit). The controller, per actuator i = 1..m, from the plan's setpoints (evaluated
exactly from the collocation polynomials) and the engine's actuator state q, q_d:

    f_cmd,i = f_ff,i(t) + K_p,i (q_ref,i - q_i) + K_d,i (q_d_ref,i - q_d,i)
    f_i     = clip(f_cmd,i, -f_limit, f_limit)                    (what the drive gives)
    on the actuated body: f_i - c q_d,i - F_c tanh(q_d,i / v_c)   (rail friction)

f_ff: pmplan's inverse dynamics along the plan (nominal model; zero if feedforward is
off). Gains from a bandwidth omega = 2 pi bandwidth [rad/s] and damping zeta:
K_p,i = m_i omega^2, K_d,i = 2 zeta m_i omega, with m_i the diagonal of the actuator-space
mass matrix J_q^-T M_eta J_q^-1 [kg] at the start pose. The engine's platform is
compared with the plan's: its task coordinates eta (``EngineModel.platform_eta``), its
reference point P [m] (whose components across the task coordinates are the parasitic
translations) and its rotation (the angle of R_ref^T R [rad], parasitic rotations
included). Sizes and names come from the mechanism (n, m, eta's names). A motion that is
not tracked within the stated errors, or on which the engine fails, is a finding of the
run.

With ``TrackingOptions.mpc`` set, ``compare`` also runs the model-predictive controller
(``pmplan.control.mpc.MPC``, run "mpc") against the same plant: sampled every
``MPCOptions.sample_time`` (a multiple of the engine step) on the engine's state at the
start of the step, its command held until the next sample (zero-order hold), its force
limit the drives' (``Mismatch.f_limit``) unless the options give one. The feedforward +
PD law stays continuous (evaluated at every Newton iterate of the engine). A kick
(``Mismatch.kick``) starts the plant off the plan's start pose.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pmplan.control.mpc import MPC, MPCOptions, StepInfo
from pmplan.control.solution import LoadedResult
from pmplan.crosscheck import (
    CrosscheckError,
    EngineModel,
    EngineSettings,
    Motion,
    build_engine_model,
    simulate,
    step_count,
)
from pmplan.crosscheck.backend import load_exudyn
from pmplan.model.robot import Robot
from pmplan.motion.trajectory import column_block

#: Dimension of space (the platform point P (3,)).
SPACE = 3

__all__ = [
    "Mismatch",
    "TrackingOptions",
    "TrackingRun",
    "compare",
    "kick",
    "mpc_ratio",
    "pd_gains",
    "plant",
    "track",
]

#: Engine steps per MPC sample must be an integer to within this [-].
SAMPLE_TOL = 1e-9


@dataclass(frozen=True)
class Mismatch:
    """How the plant differs from the planner's model.

    payload: the platform's mass and inertia scaled by (1 + payload) [-] (0.2: +20 %);
    viscous: rail viscous friction c [N s/m]; coulomb: rail Coulomb friction F_c [N],
    smoothed as F_c tanh(q_d / coulomb_speed) (coulomb_speed [m/s]); f_limit: the drives'
    force limit [N] (None: unlimited); kick (n,) [SI]: the plant starts at eta_plan(0) +
    kick, at the plan's start velocity (None: on the plan; ``kick()`` makes one).
    """

    payload: float = 0.0
    viscous: float = 0.0
    coulomb: float = 0.0
    coulomb_speed: float = 1e-3
    f_limit: float | None = None
    kick: tuple[float, ...] | None = None

    def describe(self) -> str:
        """One line: the mismatch in words ("none" if nominal)."""
        parts = []
        if self.payload:
            parts.append(f"payload {100 * self.payload:+g} %")
        if self.viscous:
            parts.append(f"viscous friction {self.viscous:g} N s/m")
        if self.coulomb:
            parts.append(f"Coulomb friction {self.coulomb:g} N")
        if self.f_limit is not None:
            parts.append(f"force limit {self.f_limit:g} N")
        if self.kick is not None and any(self.kick):
            parts.append("start kick (" + ", ".join(f"{v:.3g}" for v in self.kick) + ") SI")
        return ", ".join(parts) or "none"


def kick(robot: Robot, length: float = 1e-4, angle: float = np.deg2rad(0.1)) -> tuple[float, ...]:
    """A start kick (n,) [SI] for ``Mismatch.kick``: every task coordinate of the robot's
    mechanism offset by +length [m] if it is a length (unit "m"), else by +angle [rad]
    (defaults: 0.1 mm and 0.1 deg)."""
    return tuple(length if c.unit == "m" else angle for c in robot.mechanism.eta)


@dataclass(frozen=True)
class TrackingOptions:
    """The controller and the engine run.

    bandwidth [Hz] and damping [-] of the PD on q (bandwidth 0: no PD); feedforward: add
    pmplan's inverse dynamics; step: the engine's time step [s]; q_tol [m] and eta_tol
    [m, rad] (also for the platform point P [m] and its rotation [rad]): the stated
    tracking errors; mismatch: see Mismatch; mpc: the model-predictive controller's
    options (None: compare() runs no MPC); settle [s]: the "settled" errors are the
    largest from t >= settle on (after a kick has died out).
    """

    bandwidth: float = 20.0
    damping: float = 1.0
    feedforward: bool = True
    step: float = 5e-4
    q_tol: float = 1e-5
    eta_tol: float = 1e-4
    mismatch: Mismatch = field(default_factory=Mismatch)
    mpc: MPCOptions | None = None
    settle: float = 0.02

    def with_changes(self, **kw: Any) -> TrackingOptions:
        """A copy with some fields replaced."""
        return dataclasses.replace(self, **kw)


@dataclass
class TrackingRun:
    """One closed-loop run on the engine's step grid (k steps, m actuators, n task
    coordinates).

    t (k,) [s]; q_ref, q (k, m) [m] the plan's and the engine's actuator coordinates;
    eta_ref, eta (k, n) [SI]; P_ref, P (k, 3) [m] the platform reference point (its
    parasitic translations included); rotation_error (k,) [rad] the angle of R_ref^T R;
    f_plan (k, m) [N] the plan's forces (inverse dynamics along it); f_given (k, m) [N]
    what the drives gave (after the force limit); Kp (m,) [N/m], Kd (m,) [N s/m];
    eta_names: the task coordinates' names; findings: what did not hold (empty: tracked
    within the stated errors); failed: the engine stopped before the end (the arrays end
    there); controller: "ff_pd" (feedforward + PD, or PD alone) or "mpc"; mpc: the MPC's
    figures (step counts, saturated steps, step-time p50, p99, max [s]; None for the PD
    runs); mpc_steps: its per-step log (columns t, path, qp_solved, saturated, slack,
    step_time, cpu_time, f1..fm).
    """

    label: str
    options: TrackingOptions
    t: np.ndarray
    q_ref: np.ndarray
    q: np.ndarray
    eta_ref: np.ndarray
    eta: np.ndarray
    P_ref: np.ndarray
    P: np.ndarray
    rotation_error: np.ndarray
    f_plan: np.ndarray
    f_given: np.ndarray
    Kp: np.ndarray
    Kd: np.ndarray
    eta_names: tuple[str, ...] = ("z", "theta", "phi")
    findings: list[str] = field(default_factory=list)
    failed: bool = False
    controller: str = "ff_pd"
    mpc: dict[str, Any] | None = None
    mpc_steps: dict[str, np.ndarray] | None = None

    @property
    def m(self) -> int:
        """Number of actuators."""
        return int(self.Kp.size)

    @property
    def q_error_max(self) -> np.ndarray:
        """max_t |q - q_ref| (m,) [m]."""
        return _max_abs(self.q - self.q_ref, self.m)

    @property
    def eta_error_max(self) -> np.ndarray:
        """max_t |eta - eta_ref| (n,) [SI]."""
        return _max_abs(self.eta - self.eta_ref, len(self.eta_names))

    @property
    def q_error_rms(self) -> np.ndarray:
        """The RMS over the run's steps of q - q_ref (m,) [m]."""
        return _rms(self.q - self.q_ref, self.m)

    @property
    def eta_error_rms(self) -> np.ndarray:
        """The RMS over the run's steps of eta - eta_ref (n,) [SI]."""
        return _rms(self.eta - self.eta_ref, len(self.eta_names))

    @property
    def q_error_settled(self) -> np.ndarray:
        """max |q - q_ref| from t >= options.settle on (m,) [m]."""
        s = self.t >= self.options.settle
        return _max_abs((self.q - self.q_ref)[s], self.m)

    @property
    def eta_error_settled(self) -> np.ndarray:
        """max |eta - eta_ref| from t >= options.settle on (n,) [SI]."""
        s = self.t >= self.options.settle
        return _max_abs((self.eta - self.eta_ref)[s], len(self.eta_names))

    @property
    def position_error_max(self) -> np.ndarray:
        """max_t |P - P_ref| per base axis (3,) [m]."""
        return _max_abs(self.P - self.P_ref, SPACE)

    @property
    def rotation_error_max(self) -> float:
        """max_t of the platform's rotation error [rad]."""
        return float(self.rotation_error.max()) if self.rotation_error.size else float("nan")

    @property
    def tracked(self) -> bool:
        """True if the engine ran to the end within the stated errors."""
        return not self.findings

    def summary(self) -> dict[str, Any]:
        """The figures of summary.json for this run."""
        if self.controller == "mpc":
            head: dict[str, Any] = {"label": self.label, "controller": "mpc", "mpc": self.mpc}
        else:
            head = {
                "label": self.label,
                "controller": "ff_pd",
                "feedforward": self.options.feedforward,
                "bandwidth_Hz": self.options.bandwidth,
                "Kp_N_per_m": self.Kp,
                "Kd_Ns_per_m": self.Kd,
            }
        return head | {
            "mismatch": self.options.mismatch.describe(),
            "tracked": self.tracked,
            "failed": self.failed,
            "findings": self.findings,
            "t_end_s": float(self.t[-1]) if self.t.size else 0.0,
            "q_error_max_m": self.q_error_max,
            "eta_names": list(self.eta_names),
            "eta_error_max_SI": self.eta_error_max,
            "settle_s": self.options.settle,
            "q_error_settled_m": self.q_error_settled,
            "eta_error_settled_SI": self.eta_error_settled,
            "q_error_rms_m": self.q_error_rms,
            "eta_error_rms_SI": self.eta_error_rms,
            "platform_position_error_max_m": self.position_error_max,
            "platform_rotation_error_max_rad": self.rotation_error_max,
            "f_given_minus_plan_max_N": _max_abs(self.f_given - self.f_plan, self.m),
            "peak_abs_f_given_N": _max_abs(self.f_given, self.m),
        }

    def columns(self) -> dict[str, np.ndarray]:
        """tracking CSV columns: t [s], q{i}_ref, q{i} [m], eta's names _ref and engine
        [SI], P{x,y,z}_ref and engine [m], rotation_error [rad], f{i}_plan, f{i} (given) [N]."""
        cols: dict[str, np.ndarray] = {"t": self.t}
        for i in range(self.m):
            cols[f"q{i + 1}_ref"] = self.q_ref[:, i]
            cols[f"q{i + 1}"] = self.q[:, i]
        for i, n in enumerate(self.eta_names):
            cols[f"{n}_ref"] = self.eta_ref[:, i]
            cols[n] = self.eta[:, i]
        for i, n in enumerate("xyz"):
            cols[f"P{n}_ref"] = self.P_ref[:, i]
            cols[f"P{n}"] = self.P[:, i]
        cols["rotation_error"] = self.rotation_error
        for i in range(self.m):
            cols[f"f{i + 1}_plan"] = self.f_plan[:, i]
            cols[f"f{i + 1}"] = self.f_given[:, i]
        return cols


def _max_abs(a: np.ndarray, width: int) -> np.ndarray:
    return np.abs(a).max(axis=0) if a.size else np.full(width, np.nan)


def _rms(a: np.ndarray, width: int) -> np.ndarray:
    return np.sqrt(np.mean(a**2, axis=0)) if a.size else np.full(width, np.nan)


def plant(robot: Robot, mismatch: Mismatch) -> Robot:
    """The engine's robot: ``robot`` with the platform body's mass and inertia times
    (1 + payload) (the same robot if payload is 0). The platform body is the parameters'
    field named ``Mechanism.platform_body``, with a mass [kg] and principal inertias
    (3,) [kg m^2]; ValueError if the robot's parameters have none."""
    if mismatch.payload == 0.0:
        return robot
    if not mismatch.payload > -1.0:
        raise ValueError(f"payload: {mismatch.payload!r} must be > -1 (a fraction of the mass)")
    p = robot.params
    key = robot.mechanism.platform_body
    body = getattr(p, key, None)
    if body is None or not hasattr(body, "mass") or not hasattr(body, "inertia"):
        raise ValueError(f"{robot.mechanism.title}: no platform body {key!r} to load a payload on")
    k = 1.0 + mismatch.payload
    scaled = dataclasses.replace(
        body, mass=body.mass * k, inertia=tuple(k * v for v in np.ravel(body.inertia))
    )
    return Robot(dataclasses.replace(p, **{key: scaled, "name": f"{p.name} (payload x{k:g})"}))


def pd_gains(
    robot: Robot, eta: np.ndarray, bandwidth: float, damping: float
) -> tuple[np.ndarray, np.ndarray]:
    """(K_p (m,) [N/m], K_d (m,) [N s/m]) for a bandwidth [Hz] and damping [-] at eta (n,)
    (module doc; J_q square: m = n)."""
    eta = np.asarray(eta, float)
    J = np.asarray(robot.fn.maps(eta=eta, eta_d=np.zeros_like(eta))["J_q"])
    J_inv = np.linalg.inv(J)
    M_q = J_inv.T @ np.asarray(robot.fn.mass_matrix(eta=eta)["M_eta"]) @ J_inv
    m = np.diag(M_q)
    w = 2.0 * np.pi * bandwidth
    return m * w**2, 2.0 * damping * m * w


class _Reference:
    """q_ref, q_d_ref (m,) [m, m/s] and f_ff (m,) [N] at time t, cached per t."""

    def __init__(self, result: LoadedResult) -> None:
        self.result = result
        self._cache: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        hit = self._cache.get(t)
        if hit is not None:
            return hit
        tt = min(max(t, 0.0), self.result.duration)
        x = self.result.evaluate(np.array([tt])).extra

        new = tuple(column_block(x, p, sfx)[0] for p, sfx in (("q", ""), ("q", "_d"), ("f", "")))
        if len(self._cache) > 64:
            self._cache.clear()
        self._cache[t] = new
        return new


def _drive_force(
    opts: TrackingOptions, ref: _Reference, Kp: np.ndarray, Kd: np.ndarray,
    t: float, q: np.ndarray, q_d: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """What the drives give at t for the engine's actuator state (q, q_d) (m,) [N]."""
    q_ref, q_d_ref, f_ff = ref(t)
    f = Kp * (q_ref - q) + Kd * (q_d_ref - q_d)
    if opts.feedforward:
        f = f + f_ff
    lim = opts.mismatch.f_limit
    return f if lim is None else np.clip(f, -lim, lim)


def _friction(m: Mismatch, q_d: np.ndarray) -> np.ndarray:
    """Rail friction on the actuated bodies (m,) [N] (opposing q_d)."""
    return -m.viscous * q_d - m.coulomb * np.tanh(q_d / m.coulomb_speed)


def _start_motion(result: LoadedResult, mismatch: Mismatch) -> Motion:
    """The engine's motion for its initial state: the plan, shifted by the kick."""
    traj = result.evaluate(np.linspace(0.0, result.duration, 5))
    if mismatch.kick is not None:
        k = np.asarray(mismatch.kick, float)
        if k.shape != (result.robot.mechanism.n,):
            raise ValueError(f"Mismatch.kick: {mismatch.kick!r} is not one value per eta")
        traj = dataclasses.replace(traj, eta=traj.eta + k)
    return Motion(traj)


def track(
    result: LoadedResult, options: TrackingOptions, label: str = "run",
    controller: str = "ff_pd",
) -> TrackingRun:  # fmt: skip
    """One closed-loop run of the plan in the engine (see module doc) with the controller
    "ff_pd" (feedforward + PD, PD alone if options.feedforward is off) or "mpc"
    (options.mpc, default MPCOptions()). Never raises for a motion that cannot be tracked:
    the engine's failure becomes a finding."""
    if controller not in ("ff_pd", "mpc"):
        raise ValueError(f"controller: {controller!r} is not 'ff_pd' or 'mpc'")
    robot = result.robot
    opts = options
    motion = _start_motion(result, opts.mismatch)
    ref = _Reference(result)
    Kp, Kd = pd_gains(robot, result.evaluate(np.zeros(1)).eta[0], opts.bandwidth, opts.damping)
    n = step_count(result.duration, opts.step)
    h = result.duration / n
    mpc_law = _MPCLaw(result, opts, h) if controller == "mpc" else None

    def law(t: float, model: EngineModel) -> np.ndarray:
        q, q_d = model.slider_state()
        if mpc_law is not None:
            f = mpc_law(t, model)
        else:
            f = _drive_force(opts, ref, Kp, Kd, t, q, q_d)
        return f + _friction(opts.mismatch, q_d)

    model = build_engine_model(plant(robot, opts.mismatch), motion, forces=law)
    model.add_platform_sensors()
    for i, body in enumerate(model.actuated):
        model.add_node_sensor(f"pos{i + 1}", body, "Position")
        model.add_node_sensor(f"vel{i + 1}", body, "Velocity")
    t = np.linspace(0.0, result.duration, n + 1)
    findings: list[str] = []
    failed = False
    try:
        settings = EngineSettings(step=h, loads_jacobian=2)  # PD, friction: stiff loads
        simulate(model, settings, 0.0, result.duration, n)
    except CrosscheckError as exc:
        failed = True
        data = np.asarray(model.mbs.GetSensorStoredData(model.sensors["pos1"]))
        t_last = float(data[-1, 0]) if data.size else 0.0
        t = t[t <= t_last + 1e-12]
        findings.append(f"the engine stopped at t = {t_last:.4g} s: {exc}")
    run = _collect(result, opts, label, model, t, ref, Kp, Kd, findings, failed, mpc_law)
    return run


class _MPCLaw:
    """The MPC as the engine's force law: a new command at each sample time (from the
    engine's state at the start of the step), held in between (zero-order hold)."""

    def __init__(self, result: LoadedResult, opts: TrackingOptions, h: float) -> None:
        mo = opts.mpc or MPCOptions()
        if mo.f_max is None and opts.mismatch.f_limit is not None:
            mo = dataclasses.replace(mo, f_max=opts.mismatch.f_limit)
        ratio = mo.sample_time / h
        if abs(ratio - round(ratio)) > SAMPLE_TOL * max(1.0, ratio) or round(ratio) < 1:
            raise ValueError(
                f"MPCOptions.sample_time {mo.sample_time:g} s is not a multiple of the engine "
                f"step {h:g} s (TrackingOptions.step {opts.step:g} s rounded to the duration)"
            )
        self.options = mo
        self.mpc = MPC.from_result(result, mo)
        self.every = int(round(ratio))  # engine steps per sample
        self.h = h
        self.commands: list[np.ndarray] = []  # per sample j, held over its steps
        self.infos: list[StepInfo] = []

    def sample_of(self, t: float) -> int:
        """The sample whose hold interval contains the engine step ending at t [s]."""
        if t <= 0.0:
            return 0
        return int(np.floor((t - self.h) / (self.every * self.h) + 1e-6))

    def __call__(self, t: float, model: EngineModel) -> np.ndarray:
        j = self.sample_of(t)
        while len(self.commands) <= j:  # a new sample: the state at the step's start
            jj = len(self.commands)
            q, q_d = _slider_state_at_start(model, t <= 0.0)
            f, info = self.mpc.step(jj * self.options.sample_time, q, q_d)
            self.commands.append(f)
            self.infos.append(info)
        return self.commands[j]

    def given(self, t: np.ndarray) -> np.ndarray:
        """The commands (k, m) [N] held at the engine's step times t (k,) [s]."""
        idx = np.array([min(self.sample_of(float(tk)), len(self.commands) - 1) for tk in t])
        return np.asarray(self.commands)[idx] if len(idx) else np.empty((0, self.mpc.m))

    def step_columns(self) -> dict[str, np.ndarray]:
        """mpc_steps CSV columns, one row per control step: t [s], path (0: closed form,
        1: warm start on the shifted active set, 2: DAQP), qp_solved (1 unless DAQP's
        status was not "solved"), saturated (0/1),
        slack [SI], step_time, cpu_time [s], f1..fm [N] (the command)."""
        inf = self.infos
        cols: dict[str, np.ndarray] = {
            "t": np.array([i.k for i in inf], float) * self.options.sample_time,
            "path": np.array([("closed_form", "warm", "qp").index(i.path) for i in inf], float),
            "qp_solved": np.array([i.qp_status in ("", "solved") for i in inf], float),
            "saturated": np.array([i.saturated for i in inf], float),
            "slack": np.array([i.slack for i in inf], float),
            "step_time": np.array([i.solve_time for i in inf], float),
            "cpu_time": np.array([i.cpu_time for i in inf], float),
        }
        f = np.asarray(self.commands).reshape(len(inf), -1)
        for i in range(f.shape[1]):
            cols[f"f{i + 1}"] = f[:, i]
        return cols

    def summary(self) -> dict[str, Any]:
        """The MPC's figures for summary.json: options, step counts and step times [s]."""
        st = self.mpc.stats
        o = self.options
        return {
            "horizon": o.horizon,
            "sample_time_s": o.sample_time,
            "bandwidth_Hz": o.bandwidth,
            "damping": o.damping,
            "f_max_N": self.mpc.f_max,
            "observer_gain": o.observer_gain,
            "steps": st.steps,
            "closed_form_steps": st.closed_form,
            "warm_steps": st.warm,
            "qp_steps": st.qp,
            "qp_failed_steps": st.qp_failed,
            "saturated_steps": st.saturated,
            "softened_steps": st.softened,
            "step_time_s": st.percentiles(),
            "step_cpu_time_s": st.percentiles(cpu=True),
        }


def _slider_state_at_start(model: EngineModel, initial: bool) -> tuple[np.ndarray, np.ndarray]:
    """The engine's actuator state q, q_d (m,) [m, m/s] at the start of the current step
    (initial: the initial state, before the first step)."""
    exu, _, _ = load_exudyn()
    cfg = exu.ConfigurationType.Current if initial else exu.ConfigurationType.StartOfStep
    m = len(model.actuated)
    q, q_d = np.empty(m), np.empty(m)
    for i, (body, (k, s)) in enumerate(zip(model.actuated, model.rail_axes, strict=True)):
        node = model.nodes[body]
        pos = model.mbs.GetNodeOutput(node, exu.OutputVariableType.Position, configuration=cfg)
        vel = model.mbs.GetNodeOutput(node, exu.OutputVariableType.Velocity, configuration=cfg)
        q[i] = s * pos[k] - model.rail_offset[i]
        q_d[i] = s * vel[k]
    return q, q_d


def _collect(
    result: LoadedResult, opts: TrackingOptions, label: str, model: EngineModel,
    t: np.ndarray, ref: _Reference, Kp: np.ndarray, Kd: np.ndarray,
    findings: list[str], failed: bool, mpc_law: _MPCLaw | None = None,
) -> TrackingRun:  # fmt: skip
    """The run's arrays from the engine's sensors at times t, and its findings."""
    robot = result.robot
    n, m = robot.mechanism.n, robot.mechanism.m
    if t.size:
        axes = model.rail_axes  # actuator i: s times the node's coordinate k
        q = np.column_stack(
            [s * model.stored(f"pos{i + 1}", t)[:, k] - model.rail_offset[i]
             for i, (k, s) in enumerate(axes)]
        )  # fmt: skip
        q_d = np.column_stack(
            [s * model.stored(f"vel{i + 1}", t)[:, k] for i, (k, s) in enumerate(axes)]
        )
        plan = result.evaluate(t)
        eta, _ = model.platform_eta(t, guess=plan.eta)
        P, R = model.platform_pose(t)
        ik = robot.fn.ik(eta=plan.eta.T)
        P_ref = np.asarray(ik["P"], float).T
        R_ref = np.asarray(ik["R"], float).reshape(SPACE, -1, SPACE).transpose(1, 0, 2)
        rot_err = _rotation_angle(np.einsum("kji,kjl->kil", R_ref, R))
        plan_q = column_block(plan.extra, "q")
        f_plan = column_block(plan.extra, "f")
        if mpc_law is not None:
            f_given = mpc_law.given(t)
            lim = opts.mismatch.f_limit
            f_given = f_given if lim is None else np.clip(f_given, -lim, lim)
        else:
            f_given = np.array(
                [_drive_force(opts, ref, Kp, Kd, tk, q[k], q_d[k]) for k, tk in enumerate(t)]
            )
        eta_ref = plan.eta
    else:
        q = plan_q = f_plan = f_given = np.empty((0, m))
        eta = eta_ref = np.empty((0, n))
        P = P_ref = np.empty((0, SPACE))
        rot_err = np.empty(0)
    run = TrackingRun(
        label, opts, t, plan_q, q, eta_ref, eta, P_ref, P, rot_err, f_plan, f_given, Kp, Kd,
        eta_names=robot.mechanism.eta_names,
    )  # fmt: skip
    run.failed = failed
    if mpc_law is not None:
        run.controller = "mpc"
        run.mpc = mpc_law.summary()
        run.mpc_steps = mpc_law.step_columns()
        run.Kp = run.Kd = np.zeros(m)
    run.findings = findings + _error_findings(run)
    return run


def _rotation_angle(R: np.ndarray) -> np.ndarray:
    """The rotation angle (k,) [rad] of rotation matrices R (k, 3, 3) (accurate near 0:
    from the skew part and the trace)."""
    skew = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]])
    return np.arctan2(0.5 * np.linalg.norm(skew, axis=0), 0.5 * (np.trace(R, axis1=1, axis2=2) - 1))


def _error_findings(run: TrackingRun) -> list[str]:
    """The stated errors that the run exceeds, and the time the drives spent at their limit."""
    o = run.options
    out: list[str] = []
    if run.t.size == 0:
        return out
    eq, ee, eP = run.q_error_max, run.eta_error_max, run.position_error_max
    if np.any(eq > o.q_tol):
        i = int(np.argmax(eq))
        out.append(f"q error {eq[i]:.3g} m (actuator {i + 1}) exceeds the stated {o.q_tol:g} m")
    for i, name in enumerate(run.eta_names):
        if ee[i] > o.eta_tol:
            out.append(f"eta error {ee[i]:.3g} in {name} exceeds the stated {o.eta_tol:g}")
    for i, axis in enumerate("xyz"):
        if eP[i] > o.eta_tol:
            out.append(f"platform {axis} error {eP[i]:.3g} m exceeds the stated {o.eta_tol:g} m")
    if run.rotation_error_max > o.eta_tol:
        out.append(
            f"platform rotation error {run.rotation_error_max:.3g} rad exceeds the stated "
            f"{o.eta_tol:g} rad"
        )
    lim = o.mismatch.f_limit
    if lim is not None:
        at = np.abs(run.f_given) >= lim * (1 - 1e-12)
        for i in range(run.m):
            if np.any(at[:, i]):
                share = 100.0 * float(np.mean(at[:, i]))
                out.append(f"drive {i + 1} at its {lim:g} N limit for {share:.1f} % of the motion")
    return out


def compare(result: LoadedResult, options: TrackingOptions) -> dict[str, TrackingRun]:
    """The run with the options' feedforward setting ("ff_pd", or "pd" if off) and, when
    feedforward is on and the PD has a bandwidth, the same with feedforward off ("pd");
    with options.mpc, the MPC's run ("mpc") against the same plant."""
    runs = {}
    if options.feedforward:
        runs["ff_pd" if options.bandwidth > 0 else "ff"] = track(
            result, options, "feedforward + PD"
        )
    if options.bandwidth > 0:
        runs["pd"] = track(result, options.with_changes(feedforward=False), "PD alone")
    if options.mpc is not None:
        runs["mpc"] = track(result, options, "MPC", controller="mpc")
    return runs


def mpc_ratio(runs: dict[str, TrackingRun]) -> dict[str, float] | None:
    """The MPC's errors over feedforward + PD's [-] (None unless both runs exist), as the
    max over the run ("q_error", "eta_error"), from options.settle on ("*_settled"), and
    the RMS ("*_rms"): for q the largest over the actuators of each over the largest of
    the other; for eta the worst of the task coordinates' ratios (units differ)."""
    if "mpc" not in runs or "ff_pd" not in runs:
        return None
    a, b = runs["mpc"], runs["ff_pd"]
    out = {}
    for key, attr in (
        ("q_error", "q_error_max"), ("eta_error", "eta_error_max"),
        ("q_error_settled", "q_error_settled"), ("eta_error_settled", "eta_error_settled"),
        ("q_error_rms", "q_error_rms"), ("eta_error_rms", "eta_error_rms"),
    ):  # fmt: skip
        x, y = getattr(a, attr), getattr(b, attr)
        out[key] = float(np.max(x) / np.max(y) if key.startswith("q") else np.max(x / y))
    return out


def error_ratio(runs: dict[str, TrackingRun]) -> dict[str, float] | None:
    """max q error and max eta error of feedforward + PD over those of PD alone [-]
    (None unless both runs exist)."""
    if "ff_pd" not in runs or "pd" not in runs:
        return None
    a, b = runs["ff_pd"], runs["pd"]
    return {
        "q_error": float(np.max(a.q_error_max) / np.max(b.q_error_max)),
        "eta_error": float(np.max(a.eta_error_max) / np.max(b.eta_error_max)),
    }
