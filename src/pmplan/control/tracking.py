"""Closed-loop tracking of a planned motion in the Exudyn multibody engine.

    runs = compare(pmplan.load_result("results/paper_min_peak_force"), TrackingOptions())
    runs["ff_pd"].q_error_max, runs["pd"].q_error_max

The plant is the engine's model of the cross-check (``pmplan.crosscheck``: seven rigid
bodies, the joints of MODEL.md, free sliders loaded along their rails), built from the
result's robot file, optionally mismatched (``Mismatch``: payload, rail friction, a
force limit). The controller, per actuator i, from the plan's setpoints (evaluated
exactly from the collocation polynomials) and the engine's slider state q, q_d:

    f_cmd,i = f_ff,i(t) + K_p,i (q_ref,i - q_i) + K_d,i (q_d_ref,i - q_d,i)
    f_i     = clip(f_cmd,i, -f_limit, f_limit)                    (what the drive gives)
    on the slider: f_i - c q_d,i - F_c tanh(q_d,i / v_c)           (rail friction)

f_ff: pmplan's inverse dynamics along the plan (nominal model; zero if feedforward is
off). Gains from a bandwidth omega = 2 pi bandwidth [rad/s] and damping zeta:
K_p,i = m_i omega^2, K_d,i = 2 zeta m_i omega, with m_i the diagonal of the actuator-space
mass matrix J_q^-T M_eta J_q^-1 [kg] at the start pose. A motion that is not tracked
within the stated errors, or on which the engine fails, is a finding of the run.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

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
from pmplan.model.robot import Robot

__all__ = ["Mismatch", "TrackingOptions", "TrackingRun", "compare", "pd_gains", "plant", "track"]

#: Slider coordinate of each rail in the engine: Y, Y, X.
_RAIL_AXIS = (1, 1, 0)


@dataclass(frozen=True)
class Mismatch:
    """How the plant differs from the planner's model.

    payload: the platform's mass and inertia scaled by (1 + payload) [-] (0.2: +20 %);
    viscous: rail viscous friction c [N s/m]; coulomb: rail Coulomb friction F_c [N],
    smoothed as F_c tanh(q_d / coulomb_speed) (coulomb_speed [m/s]); f_limit: the drives'
    force limit [N] (None: unlimited).
    """

    payload: float = 0.0
    viscous: float = 0.0
    coulomb: float = 0.0
    coulomb_speed: float = 1e-3
    f_limit: float | None = None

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
        return ", ".join(parts) or "none"


@dataclass(frozen=True)
class TrackingOptions:
    """The controller and the engine run.

    bandwidth [Hz] and damping [-] of the PD on q (bandwidth 0: no PD); feedforward: add
    pmplan's inverse dynamics; step: the engine's time step [s]; q_tol [m] and eta_tol
    [m, rad] (also for x, y [m]): the stated tracking errors; mismatch: see Mismatch.
    """

    bandwidth: float = 20.0
    damping: float = 1.0
    feedforward: bool = True
    step: float = 5e-4
    q_tol: float = 1e-5
    eta_tol: float = 1e-4
    mismatch: Mismatch = field(default_factory=Mismatch)

    def with_changes(self, **kw: Any) -> TrackingOptions:
        """A copy with some fields replaced."""
        return dataclasses.replace(self, **kw)


@dataclass
class TrackingRun:
    """One closed-loop run on the engine's step grid.

    t (n,) [s]; q_ref, q (n, 3) [m] the plan's and the engine's actuator coordinates;
    eta_ref, eta (n, 3) [m, rad, rad]; xy_ref, xy (n, 2) [m] the platform's parasitic
    x, y; f_plan (n, 3) [N] the plan's forces (inverse dynamics along it); f_given (n, 3)
    [N] what the drives gave (after the force limit); Kp (3,) [N/m], Kd (3,) [N s/m];
    findings: what did not hold (empty: tracked within the stated errors);
    failed: the engine stopped before the end (the arrays end there).
    """

    label: str
    options: TrackingOptions
    t: np.ndarray
    q_ref: np.ndarray
    q: np.ndarray
    eta_ref: np.ndarray
    eta: np.ndarray
    xy_ref: np.ndarray
    xy: np.ndarray
    f_plan: np.ndarray
    f_given: np.ndarray
    Kp: np.ndarray
    Kd: np.ndarray
    findings: list[str] = field(default_factory=list)
    failed: bool = False

    @property
    def q_error_max(self) -> np.ndarray:
        """max_t |q - q_ref| (3,) [m]."""
        return _max_abs(self.q - self.q_ref, 3)

    @property
    def eta_error_max(self) -> np.ndarray:
        """max_t |eta - eta_ref| (3,) [m, rad, rad]."""
        return _max_abs(self.eta - self.eta_ref, 3)

    @property
    def xy_error_max(self) -> np.ndarray:
        """max_t |(x, y) - (x, y)_ref| (2,) [m]."""
        return _max_abs(self.xy - self.xy_ref, 2)

    @property
    def tracked(self) -> bool:
        """True if the engine ran to the end within the stated errors."""
        return not self.findings

    def summary(self) -> dict[str, Any]:
        """The figures of summary.json for this run."""
        return {
            "label": self.label,
            "feedforward": self.options.feedforward,
            "bandwidth_Hz": self.options.bandwidth,
            "Kp_N_per_m": self.Kp,
            "Kd_Ns_per_m": self.Kd,
            "mismatch": self.options.mismatch.describe(),
            "tracked": self.tracked,
            "failed": self.failed,
            "findings": self.findings,
            "t_end_s": float(self.t[-1]) if self.t.size else 0.0,
            "q_error_max_m": self.q_error_max,
            "eta_error_max_m_rad_rad": self.eta_error_max,
            "xy_error_max_m": self.xy_error_max,
            "f_given_minus_plan_max_N": _max_abs(self.f_given - self.f_plan, 3),
            "peak_abs_f_given_N": _max_abs(self.f_given, 3),
        }

    def columns(self) -> dict[str, np.ndarray]:
        """tracking CSV columns: t [s], q*_ref, q* [m], z/theta/phi _ref and engine, x, y
        _ref and engine [m], f*_plan, f* (given) [N]."""
        cols: dict[str, np.ndarray] = {"t": self.t}
        for i in range(3):
            cols[f"q{i + 1}_ref"] = self.q_ref[:, i]
            cols[f"q{i + 1}"] = self.q[:, i]
        for i, n in enumerate(("z", "theta", "phi")):
            cols[f"{n}_ref"] = self.eta_ref[:, i]
            cols[n] = self.eta[:, i]
        for i, n in enumerate(("x", "y")):
            cols[f"{n}_ref"] = self.xy_ref[:, i]
            cols[n] = self.xy[:, i]
        for i in range(3):
            cols[f"f{i + 1}_plan"] = self.f_plan[:, i]
            cols[f"f{i + 1}"] = self.f_given[:, i]
        return cols


def _max_abs(a: np.ndarray, width: int) -> np.ndarray:
    return np.abs(a).max(axis=0) if a.size else np.full(width, np.nan)


def plant(robot: Robot, mismatch: Mismatch) -> Robot:
    """The engine's robot: ``robot`` with the platform's mass and inertia times
    (1 + payload) (the same robot if payload is 0)."""
    if mismatch.payload == 0.0:
        return robot
    if not mismatch.payload > -1.0:
        raise ValueError(f"payload: {mismatch.payload!r} must be > -1 (a fraction of the mass)")
    p = robot.params
    k = 1.0 + mismatch.payload
    Ixx, Iyy, Izz = p.platform.inertia
    body = dataclasses.replace(
        p.platform, mass=p.platform.mass * k, inertia=(k * Ixx, k * Iyy, k * Izz)
    )
    return Robot(dataclasses.replace(p, platform=body, name=f"{p.name} (payload x{k:g})"))


def pd_gains(
    robot: Robot, eta: np.ndarray, bandwidth: float, damping: float
) -> tuple[np.ndarray, np.ndarray]:
    """(K_p (3,) [N/m], K_d (3,) [N s/m]) for a bandwidth [Hz] and damping [-] (module doc)."""
    J = np.asarray(robot.fn.maps(eta, np.zeros(3))[1])
    J_inv = np.linalg.inv(J)
    M_q = J_inv.T @ np.asarray(robot.fn.mass_matrix(eta)) @ J_inv
    m = np.diag(M_q)
    w = 2.0 * np.pi * bandwidth
    return m * w**2, 2.0 * damping * m * w


class _Reference:
    """q_ref, q_d_ref (3,) [m, m/s] and f_ff (3,) [N] at time t, cached per t."""

    def __init__(self, result: LoadedResult) -> None:
        self.result = result
        self._cache: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        hit = self._cache.get(t)
        if hit is not None:
            return hit
        tt = min(max(t, 0.0), self.result.duration)
        x = self.result.evaluate(np.array([tt])).extra

        def col(prefix: str, suffix: str) -> np.ndarray:
            return np.array([x[f"{prefix}{i}{suffix}"][0] for i in (1, 2, 3)])

        new = (col("q", ""), col("q", "_d"), col("f", ""))
        if len(self._cache) > 64:
            self._cache.clear()
        self._cache[t] = new
        return new


def _drive_force(
    opts: TrackingOptions, ref: _Reference, Kp: np.ndarray, Kd: np.ndarray,
    t: float, q: np.ndarray, q_d: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """What the drives give at t for the engine's slider state (q, q_d) (3,) [N]."""
    q_ref, q_d_ref, f_ff = ref(t)
    f = Kp * (q_ref - q) + Kd * (q_d_ref - q_d)
    if opts.feedforward:
        f = f + f_ff
    lim = opts.mismatch.f_limit
    return f if lim is None else np.clip(f, -lim, lim)


def _friction(m: Mismatch, q_d: np.ndarray) -> np.ndarray:
    """Rail friction on the sliders (3,) [N] (opposing q_d)."""
    return -m.viscous * q_d - m.coulomb * np.tanh(q_d / m.coulomb_speed)


def track(result: LoadedResult, options: TrackingOptions, label: str = "run") -> TrackingRun:
    """One closed-loop run of the plan in the engine (see module doc). Never raises for a
    motion that cannot be tracked: the engine's failure becomes a finding."""
    robot = result.robot
    opts = options
    traj = result.evaluate(np.linspace(0.0, result.duration, 5))
    motion = Motion(traj)
    ref = _Reference(result)
    Kp, Kd = pd_gains(robot, traj.eta[0], opts.bandwidth, opts.damping)

    def law(t: float, model: EngineModel) -> np.ndarray:
        q, q_d = model.slider_state()
        return _drive_force(opts, ref, Kp, Kd, t, q, q_d) + _friction(opts.mismatch, q_d)

    model = build_engine_model(plant(robot, opts.mismatch), motion, forces=law)
    model.add_platform_sensors()
    for i in (1, 2, 3):
        model.add_node_sensor(f"pos{i}", f"slider{i}", "Position")
        model.add_node_sensor(f"vel{i}", f"slider{i}", "Velocity")
    n = step_count(result.duration, opts.step)
    t = np.linspace(0.0, result.duration, n + 1)
    findings: list[str] = []
    failed = False
    try:
        settings = EngineSettings(step=result.duration / n, loads_jacobian=2)  # PD: stiff loads
        simulate(model, settings, 0.0, result.duration, n)
    except CrosscheckError as exc:
        failed = True
        data = np.asarray(model.mbs.GetSensorStoredData(model.sensors["pos1"]))
        t_last = float(data[-1, 0]) if data.size else 0.0
        t = t[t <= t_last + 1e-12]
        findings.append(f"the engine stopped at t = {t_last:.4g} s: {exc}")
    return _collect(result, opts, label, model, t, ref, Kp, Kd, findings, failed)


def _collect(
    result: LoadedResult, opts: TrackingOptions, label: str, model: EngineModel,
    t: np.ndarray, ref: _Reference, Kp: np.ndarray, Kd: np.ndarray,
    findings: list[str], failed: bool,
) -> TrackingRun:  # fmt: skip
    """The run's arrays from the engine's sensors at times t, and its findings."""
    if t.size:
        q = np.column_stack(
            [
                model.stored(f"pos{i + 1}", t)[:, a] - model.rail_offset[i]
                for i, a in enumerate(_RAIL_AXIS)
            ]
        )
        q_d = np.column_stack(
            [model.stored(f"vel{i + 1}", t)[:, a] for i, a in enumerate(_RAIL_AXIS)]
        )
        eta, _ = model.platform_eta(t)
        xy = model.stored("P", t)[:, :2]
        plan = result.evaluate(t)
        plan_q = np.column_stack([plan.extra[f"q{i}"] for i in (1, 2, 3)])
        f_plan = np.column_stack([plan.extra[f"f{i}"] for i in (1, 2, 3)])
        xy_ref = np.column_stack([plan.extra["x"], plan.extra["y"]])
        f_given = np.array(
            [_drive_force(opts, ref, Kp, Kd, tk, q[k], q_d[k]) for k, tk in enumerate(t)]
        )
        eta_ref = plan.eta
    else:
        q = plan_q = eta = eta_ref = f_plan = f_given = np.empty((0, 3))
        xy = xy_ref = np.empty((0, 2))
    run = TrackingRun(label, opts, t, plan_q, q, eta_ref, eta, xy_ref, xy, f_plan, f_given, Kp, Kd)
    run.failed = failed
    run.findings = findings + _error_findings(run)
    return run


def _error_findings(run: TrackingRun) -> list[str]:
    """The stated errors that the run exceeds, and the time the drives spent at their limit."""
    o = run.options
    out: list[str] = []
    if run.t.size == 0:
        return out
    eq, ee, exy = run.q_error_max, run.eta_error_max, run.xy_error_max
    if np.any(eq > o.q_tol):
        i = int(np.argmax(eq))
        out.append(f"q error {eq[i]:.3g} m (actuator {i + 1}) exceeds the stated {o.q_tol:g} m")
    names = ("z [m]", "theta [rad]", "phi [rad]")
    for i in range(3):
        if ee[i] > o.eta_tol:
            out.append(f"eta error {ee[i]:.3g} in {names[i]} exceeds the stated {o.eta_tol:g}")
    for i, n in enumerate("xy"):
        if exy[i] > o.eta_tol:
            out.append(f"parasitic {n} error {exy[i]:.3g} m exceeds the stated {o.eta_tol:g} m")
    lim = o.mismatch.f_limit
    if lim is not None:
        at = np.abs(run.f_given) >= lim * (1 - 1e-12)
        for i in range(3):
            if np.any(at[:, i]):
                share = 100.0 * float(np.mean(at[:, i]))
                out.append(f"drive {i + 1} at its {lim:g} N limit for {share:.1f} % of the motion")
    return out


def compare(result: LoadedResult, options: TrackingOptions) -> dict[str, TrackingRun]:
    """The run with the options' feedforward setting ("ff_pd", or "pd" if off) and, when
    feedforward is on and the PD has a bandwidth, the same with feedforward off ("pd")."""
    runs = {}
    if options.feedforward:
        runs["ff_pd" if options.bandwidth > 0 else "ff"] = track(
            result, options, "feedforward + PD"
        )
    if options.bandwidth > 0:
        runs["pd"] = track(result, options.with_changes(feedforward=False), "PD alone")
    return runs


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
