"""The Result of a solve, and result directories read back into one (``load_result``).

    result = pmplan.solve(problem)                 # a Result
    write_result_files(tmp, result, problem)       # trajectory.csv, summary.json, ...
    loaded = load_result(result_dir)               # a Result again: pmplan.load_result
    tr = loaded.evaluate(t)   # Trajectory: eta, eta_d, eta_dd, parasitic, q, q_d, q_dd, f

One type for solved and loaded results: a loaded Result has the figures summary.json
records (status, objective, terms, iterations, times, sizes, verification, design), the
dense trajectory of trajectory.csv, the robot of robot.toml and the polynomials of
solution.npz; only ``raw`` (the NLP's own solution) is not saved. The files themselves
are ``pmplan.io.results`` (plain arrays and dicts, every entry checked).

The polynomials: on interval k (of N equal lengths h = T / N) the NLP's state x = (p,
p_d, p_dd) (p = eta, or the path parameter s) is the Lagrange polynomial through its
values X[:, k, j] at t = (k + tau_j) h; eta, eta_d, eta_dd are ``to_eta(x)`` (the
identity, or the path map). This is what ``pmplan.planning.planner.dense_samples``
samples; at t = T the final state. The model (``Robot``) adds the parasitic coordinates
(by the mechanism's names) [SI], q [m], q_d [m/s], q_dd = J_q eta_dd + J_q_d eta_d
[m/s^2] and the feedforward forces f [N] (inverse dynamics), exactly at each t; sizes
and names come from ``robot.mechanism``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from pmplan.errors import ConfigError, PoseError
from pmplan.io.csvfile import read_trajectory
from pmplan.io.provenance import file_sha256
from pmplan.io.results import (
    ROBOT_FILE,
    SOLUTION_FILE,
    SUMMARY_FILE,
    TRAJECTORY_FILE,
    check_result_files,
    check_robot_file,
    check_same_columns,
    provenance_robot_sha256,
    read_solution,
    read_summary,
    write_solution_file,
)
from pmplan.io.results import write_result_files as write_files
from pmplan.model.robot import Robot
from pmplan.motion.trajectory import Trajectory, column_block
from pmplan.planning.chain import chain_to_eta
from pmplan.planning.collocation import collocation_coefficients, lagrange_matrix
from pmplan.planning.problem import BoundaryState, Problem
from pmplan.planning.solver import RawSolution

__all__ = [
    "CollocationPolynomial",
    "Result",
    "StartRelaxation",
    "Verification",
    "actuator_accelerations",
    "evaluate",
    "load_result",
    "write_result_files",
]


@dataclass(frozen=True)
class CollocationPolynomial:
    """The solved motion as piecewise polynomials (see module doc).

    tau (d+1,) [-]: interpolation points on [0, 1] (0 and the collocation points);
    X (n_x, N, d+1): the chain state at them (n_x = 3 n for eta, 3 for a path
    parameter); X_end (n_x,): at t = T; T [s]; to_eta: Function x (n_x,) -> eta,
    eta_d, eta_dd (n,) each.
    """

    tau: np.ndarray
    X: np.ndarray
    X_end: np.ndarray
    T: float
    to_eta: ca.Function

    @classmethod
    def from_result(cls, result: Result, problem: Problem | None = None) -> CollocationPolynomial:
        """The polynomials of a Result (result.polynomial; problem: unused, kept for
        callers that pass it)."""
        return result.polynomial

    @classmethod
    def of_solution(cls, raw: RawSolution, problem: Problem) -> CollocationPolynomial:
        """The polynomials of the NLP solution ``raw`` of ``problem``."""
        opt = problem.transcription
        tau = collocation_coefficients(opt.degree, opt.scheme)[0]
        n = problem.robot.mechanism.n if problem.path is None else 1
        return cls(
            tau, np.asarray(raw.X), np.asarray(raw.X_end), float(raw.T), chain_to_eta(problem, n)
        )

    @property
    def intervals(self) -> int:
        """N, the number of collocation intervals."""
        return int(self.X.shape[1])

    def state(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """eta, eta_d, eta_dd (k, n) [SI; /s; /s^2] at times t (k,) in [0, T] [s]."""
        t = np.atleast_1d(np.asarray(t, float))
        if np.any(t < 0.0) or np.any(t > self.T * (1 + 1e-12)):
            raise ValueError(f"t must lie in [0, {self.T!r}] s; got [{t.min()!r}, {t.max()!r}]")
        N = self.intervals
        h = self.T / N
        k = np.clip(np.floor(t / h).astype(int), 0, N - 1)
        s = t / h - k
        x = np.empty((self.X.shape[0], len(t)))
        for kk in np.unique(k):
            sel = k == kk
            x[:, sel] = self.X[:, kk, :] @ lagrange_matrix(self.tau, s[sel]).T
        at_end = t >= self.T
        x[:, at_end] = self.X_end[:, None]
        eta, eta_d, eta_dd = (np.asarray(v).T for v in self.to_eta.map(len(t))(x))
        return eta, eta_d, eta_dd

    def arrays(self) -> dict[str, Any]:
        """The entries of solution.npz: tau, X, X_end, T, to_eta (serialized)."""
        return {"tau": self.tau, "X": self.X, "X_end": self.X_end, "T": np.array(self.T),
                "to_eta": self.to_eta.serialize()}  # fmt: skip

    def save(self, path: Path, **extra: Any) -> None:
        """Write the polynomials (and ``extra`` scalars or strings) to an .npz file."""
        write_solution_file(Path(path), {**extra, **self.arrays()})

    @classmethod
    def load(cls, path: Path) -> tuple[CollocationPolynomial, dict[str, str]]:
        """The polynomials of an .npz file written by ``save`` and its string entries,
        every entry checked (``pmplan.io.results.read_solution``: ConfigError
        naming the file and the key)."""
        arrays, extra = read_solution(Path(path))
        return cls(**arrays), extra


def evaluate(robot: Robot, poly: CollocationPolynomial, t: np.ndarray) -> Trajectory:
    """The motion at times t (k,) [s] with the columns of trajectory.csv (the parasitic
    coordinates by name, q1..qm, q1_d..qm_d, f1..fm) and q1_dd..qm_dd [m/s^2 or rad/s^2];
    f [N] by the model's inverse dynamics. Names and sizes from ``robot.mechanism``."""
    t = np.atleast_1d(np.asarray(t, float))
    eta, eta_d, eta_dd = poly.state(t)
    extra = robot.motion_columns(eta, eta_d, eta_dd)  # checks the poses
    for i, q_dd in enumerate(actuator_accelerations(robot, eta, eta_d, eta_dd).T):
        extra[f"q{i + 1}_dd"] = q_dd
    return Trajectory(t, eta, eta_d, eta_dd, extra, eta_names=robot.mechanism.eta_names)


def actuator_accelerations(
    robot: Robot, eta: np.ndarray, eta_d: np.ndarray, eta_dd: np.ndarray
) -> np.ndarray:
    """q_dd = J_q eta_dd + J_q_d eta_d (k, m) [m/s^2] along (k, n) states (the model's
    named maps J_q, J_q_d; the poses are not checked here)."""
    n, m = robot.mechanism.n, robot.mechanism.m
    k = len(eta)
    maps = robot.fn.maps(eta=eta.T, eta_d=eta_d.T)
    J, J_d = (np.asarray(maps[key]).reshape(m, k, n).transpose(1, 0, 2) for key in ("J_q", "J_q_d"))
    return np.einsum("kij,kj->ki", J, eta_dd) + np.einsum("kij,kj->ki", J_d, eta_d)


@dataclass(frozen=True)
class Verification:
    """The dense-grid re-evaluation of a solution.

    max_limit_violation: the largest violation of any limit, relative to that limit
    (0 when all hold); worst_limit: which; force_difference: the largest |f_NLP - f_model|
    on the dense grid [N] (f_NLP: the NLP's force polynomial); force_difference_rel: the
    same over the peak force; boundary_error: largest deviation of the dense trajectory's
    ends from the boundary states (scaled); violations: per-limit relative violation;
    start_relaxation: {start component: planned - given [SI]} of a re-plan whose start
    state was relaxed (``StartRelaxation``; then ``passed`` is False: the plan does not
    start where it was asked to; empty otherwise).
    """

    max_limit_violation: float
    worst_limit: str
    force_difference: float
    force_difference_rel: float
    boundary_error: float
    passed: bool
    violations: dict[str, float] = field(default_factory=dict)
    start_relaxation: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class StartRelaxation:
    """How a re-plan's start state was relaxed (``pmplan.planning.relaxation``): no plan
    from the given start keeps the limits, so the plan starts from the nearest one that
    does (the same pose; eta_d, eta_dd moved).

    given, planned: the start state asked for (e.g. the measured one) and the one the
    plan starts from; changes: {component ("phi_dd", ...): planned - given [SI]} of every
    moved component; units: {component: unit} ("rad/s^2", ...); scaled_l1: the sum of
    |changes| in the NLP's scaling (what the penalty minimized); penalty: its weight rho;
    verified: whether the plan passed the dense verification from ``planned`` (every
    limit, the force model, the boundary states); first_status: the solver's status of
    the unrelaxed solve tried first ("" when the relaxed NLP was solved directly).
    """

    given: BoundaryState
    planned: BoundaryState
    changes: dict[str, float]
    units: dict[str, str]
    scaled_l1: float
    penalty: float
    verified: bool
    first_status: str = ""

    def describe(self) -> str:
        """The moved components, e.g. "phi_dd +0.72 rad/s^2"."""
        return ", ".join(f"{k} {v:+.3g} {self.units.get(k, '')}" for k, v in self.changes.items())


@dataclass
class Result:
    """A solved (or failed) problem. Units SI; trajectory on the dense grid with the
    columns of ``pmplan solve`` (trajectory.extra holds x, y, q*, q*_d, f*, and the
    deformation deflection1, deflection2 [m], twist1, twist2 [rad]); robot: the robot
    file it was planned for; raw: the NLP's own solution (for warm starts); design:
    the optimal design parameters {robot-file key: value [SI]} ([design]; else empty),
    design_robot: the robot with them (the one the dense verification ran on)."""

    name: str
    success: bool
    status: str
    objective: float
    terms: dict[str, float]
    duration: float
    iterations: int
    build_time: float
    solve_time: float
    trajectory: Trajectory
    verification: Verification
    n_variables: int
    n_constraints: int
    robot: Robot
    polynomial: CollocationPolynomial
    compatibility: str = "energy"
    raw: RawSolution | None = None
    robot_file: str = ""
    design: dict[str, float] = field(default_factory=dict)
    relaxation: StartRelaxation | None = None
    loaded_from: Path | None = None
    saved: dict[str, Any] = field(default_factory=dict)

    @property
    def directory(self) -> Path:
        """The result directory it was loaded from (ValueError: solved here, not loaded)."""
        if self.loaded_from is None:
            raise ValueError(f"the result {self.name!r} was solved here, not loaded from a file")
        return self.loaded_from

    @property
    def design_robot(self) -> Robot | None:
        """The robot of the optimal design parameters ([design]: ``robot``), else None."""
        return self.robot if self.design else None

    def evaluate(self, t: np.ndarray) -> Trajectory:
        """The motion at times t (k,) in [0, duration] [s], exactly from the polynomials:
        see ``evaluate``."""
        return evaluate(self.robot, self.polynomial, t)

    @property
    def f(self) -> np.ndarray:
        """Actuator forces on the dense grid (N, m) [N]."""
        return column_block(self.trajectory.extra, "f")

    @property
    def peak_forces(self) -> np.ndarray:
        """max_t |f_i| (m,) [N]."""
        return np.abs(self.f).max(axis=0)

    @property
    def force_l2(self) -> float:
        """The integral of f^T f dt on the dense grid [N^2 s] (trapezoidal)."""
        return float(np.trapezoid(np.sum(self.f**2, axis=1), self.trajectory.t))

    def summary(self) -> dict[str, Any]:
        """The figures of summary.json."""
        v = self.verification
        return {
            "problem": self.name,
            "status": self.status,
            "success": self.success,
            "objective": self.objective,
            "objective_terms": self.terms,
            "duration_s": self.duration,
            "peak_abs_force_N": self.peak_forces,
            "force_l2_N2s": self.force_l2,
            "deformation_compatibility": self.compatibility,
            **self._deformation_peaks(),
            "iterations": self.iterations,
            "build_time_s": self.build_time,
            "solve_time_s": self.solve_time,
            "n_variables": self.n_variables,
            "n_constraints": self.n_constraints,
            **(self._design_summary() if self.design else {}),
            "verification": {
                "passed": v.passed,
                "max_limit_violation_rel": v.max_limit_violation,
                "worst_limit": v.worst_limit,
                "force_difference_N": v.force_difference,
                "force_difference_rel": v.force_difference_rel,
                "boundary_error": v.boundary_error,
                "violations_rel": v.violations,
                **({"start_relaxation": v.start_relaxation} if v.start_relaxation else {}),
            },
        }

    def _deformation_peaks(self) -> dict[str, Any]:
        """summary.json's peak |deflection| [m] and |twist| [rad] (over-constrained only)."""
        cols = self.trajectory.extra
        if "deflection1" not in cols:
            return {}
        return {
            "peak_abs_deflection_m": np.abs(column_block(cols, "deflection")).max(axis=0),
            "peak_abs_twist_rad": np.abs(column_block(cols, "twist")).max(axis=0),
        }

    @property
    def _design_units(self) -> dict[str, str]:
        """The unit of each design key (the design robot's mechanism's design_keys)."""
        return dict(self.design_robot.mechanism.design_keys) if self.design_robot else {}

    def _design_summary(self) -> dict[str, Any]:
        """summary.json's design (robot-file key: optimal value [SI]) and its units."""
        return {
            "design": dict(self.design),
            "design_units": {k: self._design_units.get(k, "") for k in self.design},
            "design_robot": str(self.design_robot.params.source) if self.design_robot else "",
        }


def write_result_files(
    directory: Path,
    result: Result,
    problem: Problem,
    verbose: bool = False,
    robot_written: bool = False,
) -> None:
    """The files of a result directory (``pmplan.io.results``) into ``directory`` (an
    existing one, e.g. ``pmplan.io.output.atomic_output_dir``'s temporary directory):
    trajectory.csv, solution.npz, robot.toml (a copy of the problem's robot file; with
    robot_written, the one already there: co-design's optimal robot), summary.json
    (``result.summary()``, the problem and robot files, and the provenance: versions,
    the solver's effective options, the input files' sha256). ``pmplan solve`` adds the
    plot, solution.png."""
    from pmplan.planning.backends import get_backend

    summary = result.summary()
    summary["problem_file"] = problem.source
    summary["robot_file"] = problem.robot.params.source
    solution = {**result.polynomial.arrays(), "name": problem.name,
                "compatibility": problem.compatibility}  # fmt: skip
    backend = get_backend(problem.transcription.solver)
    ran = result.raw.stats.get("backend") if result.raw is not None else None
    write_files(
        Path(directory),
        result.trajectory.columns(),
        solution,
        summary,
        None if robot_written else problem.robot.params.source,
        inputs={"problem": problem.source, "robot": problem.robot.params.source},
        solver=backend.record(problem.transcription.ipopt, verbose, ran),
    )


def load_result(directory: str | Path) -> Result:
    """Load a result directory written by ``pmplan solve`` (or ``write_result_files``):
    solution.npz, robot.toml, trajectory.csv, summary.json, each checked and checked
    against each other (``pmplan.io.results``): ConfigError naming the file, the key and
    the value. Directories written before the one Result type load the same way."""
    d = Path(directory)
    check_result_files(d)
    summary = read_summary(d / SUMMARY_FILE)
    poly, extra = CollocationPolynomial.load(d / SOLUTION_FILE)
    if not extra.get("robot_sha256"):  # written before solution.npz recorded it
        extra.pop("robot_sha256", None)
        if (sha := provenance_robot_sha256(summary)) is not None:
            extra["robot_sha256"] = sha
    check_robot_file(d / ROBOT_FILE, file_sha256(d / ROBOT_FILE), extra)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # warned about once, when it was solved
        robot = Robot.from_file(d / ROBOT_FILE)
    _check_sizes(d / SOLUTION_FILE, poly, robot)
    trajectory = read_trajectory(d / TRAJECTORY_FILE, robot.mechanism.eta_names)
    _check_trajectory(d / TRAJECTORY_FILE, trajectory, robot, poly)
    return _from_summary(d, summary, extra, robot, poly, trajectory)


def _from_summary(
    d: Path,
    summary: dict[str, Any],
    extra: dict[str, str],
    robot: Robot,
    poly: CollocationPolynomial,
    trajectory: Trajectory,
) -> Result:
    """The Result of a checked result directory: the figures from summary.json (each of
    the type it is written with, ConfigError naming summary.json and the key if not; a
    figure it lacks is nan / 0 / empty), the rest from the other files."""
    path = d / SUMMARY_FILE
    ver = summary.get("verification", {})
    if not isinstance(ver, dict):
        raise ConfigError(path, "verification", type(ver).__name__, "expected an object")
    verification = Verification(
        max_limit_violation=_number(path, ver, "max_limit_violation_rel", "verification."),
        worst_limit=_string(path, ver, "worst_limit", "verification."),
        force_difference=_number(path, ver, "force_difference_N", "verification."),
        force_difference_rel=_number(path, ver, "force_difference_rel", "verification."),
        boundary_error=_number(path, ver, "boundary_error", "verification."),
        passed=_flag(path, ver, "passed", "verification."),
        violations=_numbers(path, ver, "violations_rel", "verification."),
        start_relaxation=_numbers(path, ver, "start_relaxation", "verification."),
    )
    robot_file = summary.get("robot_file")
    return Result(
        name=str(extra.get("name", summary.get("problem", d.name))),
        success=_flag(path, summary, "success"),
        status=_string(path, summary, "status"),
        objective=_number(path, summary, "objective"),
        terms=_numbers(path, summary, "objective_terms"),
        duration=poly.T,
        iterations=int(_number(path, summary, "iterations", default=0.0)),
        build_time=_number(path, summary, "build_time_s"),
        solve_time=_number(path, summary, "solve_time_s"),
        trajectory=trajectory,
        verification=verification,
        n_variables=int(_number(path, summary, "n_variables", default=0.0)),
        n_constraints=int(_number(path, summary, "n_constraints", default=0.0)),
        robot=robot,
        polynomial=poly,
        compatibility=str(extra.get("compatibility", "energy")),
        robot_file=robot_file if isinstance(robot_file, str) else str(d / ROBOT_FILE),
        design=_numbers(path, summary, "design"),
        loaded_from=d,
        saved=summary,
    )


def _number(
    path: Path, data: dict[str, Any], key: str, prefix: str = "", default: float = math.nan
) -> float:
    """data[key] as a float (a JSON number; missing: default)."""
    v = data.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ConfigError(path, prefix + key, v, "expected a number")
    return float(v)


def _string(path: Path, data: dict[str, Any], key: str, prefix: str = "") -> str:
    """data[key] as a string (missing: "")."""
    v = data.get(key, "")
    if not isinstance(v, str):
        raise ConfigError(path, prefix + key, v, "expected a string")
    return v


def _flag(path: Path, data: dict[str, Any], key: str, prefix: str = "") -> bool:
    """data[key] as a bool (missing: False)."""
    v = data.get(key, False)
    if not isinstance(v, bool):
        raise ConfigError(path, prefix + key, v, "expected true or false")
    return v


def _numbers(path: Path, data: dict[str, Any], key: str, prefix: str = "") -> dict[str, float]:
    """data[key] as {name: float} (missing: empty)."""
    v = data.get(key, {})
    if not isinstance(v, dict):
        raise ConfigError(path, prefix + key, type(v).__name__, "expected an object")
    return {str(k): _number(path, v, k, f"{prefix}{key}.") for k in v}


def _check_sizes(path: Path, poly: CollocationPolynomial, robot: Robot) -> None:
    """ConfigError unless the polynomials give the robot's n task coordinates."""
    n = robot.mechanism.n
    got = poly.to_eta.size1_out(0)
    if got != n:
        raise ConfigError(
            path, "to_eta", f"eta of {got}", f"{ROBOT_FILE} ({robot.mechanism.title}) has n = {n}"
        )


def _check_trajectory(
    path: Path, traj: Trajectory, robot: Robot, poly: CollocationPolynomial
) -> None:
    """ConfigError unless trajectory.csv is the motion of the polynomials (eta, eta_d,
    eta_dd at its times) with the robot's forces f1..fm (MATCH_TOL_REL)."""
    t = np.asarray(traj.t, float)
    if t[0] < 0.0 or t[-1] > poly.T * (1 + 1e-9):
        raise ConfigError(path, "t", [float(t[0]), float(t[-1])], f"outside [0, {poly.T!r}] s")
    eta, eta_d, eta_dd = poly.state(np.minimum(t, poly.T))
    want = Trajectory(t, eta, eta_d, eta_dd, eta_names=robot.mechanism.eta_names).columns()
    check_same_columns(path, traj.columns(), want, f"{SOLUTION_FILE} (another result?)")
    f_names = robot.mechanism.f_names
    if all(name in traj.extra for name in f_names):
        try:
            f = robot.actuation_forces(traj.eta, traj.eta_d, traj.eta_dd)
        except PoseError as exc:
            raise ConfigError(path, "eta", exc.eta, f"{exc.reason} for {ROBOT_FILE}") from None
        forces = {name: f[:, i] for i, name in enumerate(f_names)}
        check_same_columns(path, traj.extra, forces, f"{ROBOT_FILE}'s inverse dynamics")
