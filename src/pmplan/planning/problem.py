"""The optimal-control problem, declared: what to optimize and under which limits.

A ``Problem`` says *what* (robot, horizon, boundary states, objective, limits);
``transcription.py`` says *how* (direct collocation, IPOPT). Nothing here reads
files (``problem_file.py`` does) or touches a solver.

State x = (eta, eta_d, eta_dd) (3n,), control: the jerk eta_ddd (n,), so that
the actuator forces f(eta, eta_d, eta_dd) are continuous in time and the end
accelerations can be prescribed. SI units throughout: eta [m, rad, rad].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pmplan.model.robot import Robot
from pmplan.planning.objective import OBJECTIVE_TERMS as _TERM_DOCS

#: Objective terms and what each integrates or bounds (all SI): the registry's
#: (``pmplan.planning.objective.TERMS``, one class per term).
OBJECTIVE_TERMS = _TERM_DOCS


@dataclass(frozen=True)
class BoundaryState:
    """eta (n,) [SI, e.g. m, rad, rad], eta_d (n,) [per s], eta_dd (n,) [per s^2]
    (eta_d, eta_dd: zero where not given)."""

    eta: np.ndarray
    eta_d: np.ndarray = None  # type: ignore[assignment]
    eta_dd: np.ndarray = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        eta = np.asarray(self.eta, float)
        object.__setattr__(self, "eta", eta)
        for part in ("eta_d", "eta_dd"):
            v = getattr(self, part)
            value = np.zeros_like(eta) if v is None else np.asarray(v, float)
            object.__setattr__(self, part, value)

    @property
    def x(self) -> np.ndarray:
        """The state (3n,) = (eta, eta_d, eta_dd)."""
        return np.concatenate([self.eta, self.eta_d, self.eta_dd])


@dataclass(frozen=True)
class Horizon:
    """A fixed duration [s] (``duration``), or free within [lower, upper] [s]."""

    duration: float | None = 0.5
    lower: float = 0.01
    upper: float = 10.0
    guess: float = 0.5

    @property
    def free(self) -> bool:
        """Whether the duration is a decision variable."""
        return self.duration is None


@dataclass(frozen=True)
class Limits:
    """Limits enforced at every collocation point and checked on the dense grid.

    eta_lower, eta_upper (n,) [SI]: the workspace box;
    q_lower, q_upper (m,) [m]: actuator strokes (None: unlimited);
    q_d_max (m,) [m/s], f_max (m,) [N], eta_d_max (n,) [per s], eta_ddd_max (n,)
    [per s^3] (the jerk, the control; None: unlimited);
    reach_margin: lower bound of the mechanism's reach margins [-] (0 is the edge
    of the reachable set); singular_margin: lower bound of |det(J_q diag(1 / eta_scale))|
    (angles scaled by the mechanism's length scale);
    extra: the values of limits registered beyond these ({[limits] key: value [SI]},
    ``pmplan.planning.limits.register_limit``).
    Each limit's keys, checks, NLP rows and dense check: ``pmplan.planning.limits``.
    """

    eta_lower: np.ndarray
    eta_upper: np.ndarray
    q_lower: np.ndarray | None = None
    q_upper: np.ndarray | None = None
    q_d_max: np.ndarray | None = None
    f_max: np.ndarray | None = None
    eta_d_max: np.ndarray | None = None
    eta_ddd_max: np.ndarray | None = None
    reach_margin: float = 0.05
    singular_margin: float = 0.05
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class TranscriptionOptions:
    """intervals: number of collocation intervals; degree: collocation points per
    interval; scheme: 'radau' or 'legendre'; check_midpoints: enforce the force and
    speed limits also halfway between collocation points; ipopt: options for IPOPT;
    continuation: coarser interval counts solved first, each level warm-starting the
    next (mesh continuation; empty: solve at ``intervals`` directly); solver: a registered
    backend's name (``pmplan.planning.backends``): "auto" (the default: the condensed SQP
    where it takes the problem, else IPOPT; ``AutoBackend``), "ipopt", "fatrop" (stage-structured;
    fixed-duration problems without peak terms), "sqp" (CasADi's sqpmethod) or
    "condensed" (an SQP in the jerks on dense QPs: fixed-duration force problems); lifted:
    the model's outputs at the points as variables with equalities (a larger NLP, as
    before 0.2) instead of inline (``pmplan.planning.derivatives``)."""

    intervals: int = 50
    degree: int = 3
    scheme: str = "radau"
    check_midpoints: bool = False
    ipopt: dict[str, Any] = field(default_factory=dict)
    continuation: tuple[int, ...] = ()
    solver: str = "auto"
    lifted: bool = False


@dataclass(frozen=True)
class VerifyOptions:
    """refine: dense-grid points per collocation point; limit_tol: relative slack on
    every limit on the dense grid; force_tol: largest allowed difference between the
    NLP's force polynomial and the model on the dense grid, relative to the peak force."""

    refine: int = 10
    limit_tol: float = 5e-3
    force_tol: float = 1e-2


@dataclass(frozen=True)
class Design:
    """Robot parameters optimized beside the trajectory (co-design): keys, robot-file
    keys (the mechanism's ``design_keys``, e.g. "geometry.l1"); lower, upper (k,)
    their bounds [SI: m, kg]; guess (k,) the starting values (None: the robot's own,
    clipped into the bounds)."""

    keys: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    guess: np.ndarray | None = None

    def start(self, robot: Robot) -> np.ndarray:
        """The starting values (k,) [SI]: guess, or the robot's within the bounds."""
        mech = robot.mechanism
        g = mech.scalar_values(robot.params, self.keys) if self.guess is None else self.guess
        return np.clip(np.asarray(g, float), self.lower, self.upper)

    def scale(self) -> np.ndarray:
        """The scale (k,) [SI] of each parameter in the NLP: max(|lower|, |upper|)."""
        return np.maximum(np.abs(self.lower), np.abs(self.upper))

    def robot(self, base: Robot, values: np.ndarray) -> Robot:
        """The robot of ``base`` with the parameters set to values (k,) [SI]."""
        params = base.mechanism.replace_scalars(base.params, self.keys, [float(v) for v in values])
        label = ", ".join(f"{k} = {float(v):.6g}" for k, v in zip(self.keys, values, strict=True))
        source = f"{base.params.source} [design: {label}]"
        changed = params.with_changes(name=f"{base.params.name}_codesign", source=source)
        return Robot(changed, base.mechanism)


@dataclass(frozen=True)
class Problem:
    """A trajectory-optimization problem for one robot.

    objective: weights of OBJECTIVE_TERMS (non-zero ones are summed, each divided
    by its value on the initial guess so that weights are comparable);
    force_weights (m,): the diagonal of W in force_l2 (None: ones); path: an optional geometric
    path (pmplan.motion.path.GeometricPath) that eta must follow, eta = path(s);
    compatibility: how the deformation objectives settle the over-constraint
    ("energy", regular everywhere, or "paper", eqs. 42-43; see pmplan.analysis.reactions);
    initial_guess: a result directory or trajectory CSV to warm-start from (None: the
    quintic; see pmplan.planning.warmstart); design: robot parameters optimized beside
    the trajectory (None: the robot as given).
    Validated on construction (``pmplan.planning.validate``): a bad value raises ConfigError.
    """

    robot: Robot
    start: BoundaryState
    end: BoundaryState
    horizon: Horizon
    objective: dict[str, float]
    limits: Limits
    force_weights: np.ndarray = None  # type: ignore[assignment]
    transcription: TranscriptionOptions = field(default_factory=TranscriptionOptions)
    verify: VerifyOptions = field(default_factory=VerifyOptions)
    path: Any = None
    gridpoints: int = 200
    compatibility: str = "energy"
    name: str = "problem"
    source: str = "<memory>"
    initial_guess: str | None = None
    design: Design | None = None

    def __post_init__(self) -> None:
        """Validate on construction (also after dataclasses.replace): ConfigError naming
        the source, key and value (``pmplan.planning.validate``)."""
        from pmplan.planning.validate import validate_problem

        if self.force_weights is None:
            object.__setattr__(self, "force_weights", np.ones(self.robot.mechanism.m))
        validate_problem(self)
