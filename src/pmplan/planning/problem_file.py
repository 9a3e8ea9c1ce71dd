"""Problem files (TOML): read and validate into an ``ocp.Problem``.

The format, every key with its unit and default, is documented in
``problems/README.md``. Unknown keys are errors; every error names the file,
the key and the value (``ConfigError``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from pmplan.analysis.reactions import DEFAULT_COMPATIBILITY
from pmplan.io.files import check_file_name
from pmplan.io.toml import TableReader, read_toml
from pmplan.model.presets import PRESETS, robot_file
from pmplan.model.robot import Robot
from pmplan.planning.backends import BACKENDS, backend_names
from pmplan.planning.limits import LIMITS, limit_keys
from pmplan.planning.problem import (
    OBJECTIVE_TERMS,
    BoundaryState,
    Design,
    Horizon,
    Limits,
    Problem,
    TranscriptionOptions,
    VerifyOptions,
)
from pmplan.planning.validate import MIN_INTERVALS, check_trajectory_poses

_TOP = {"robot", "name", "description", "horizon", "start", "end", "objective", "limits",
        "transcription", "ipopt", "verify", "path", "initial_guess", "design"}  # fmt: skip
_SECTIONS = {
    "horizon": {"duration", "lower", "upper", "guess"},
    "start": {"eta", "eta_d", "eta_dd"},
    "end": {"eta", "eta_d", "eta_dd"},
    "objective": set(),  # the registered terms' keys and _OBJECTIVE_KEYS (at load time)
    "limits": set(),  # the registered limits' keys (limit_keys(), at load time)
    "transcription": {"intervals", "degree", "scheme", "check_midpoints", "solver", "lifted"},
    "verify": {"refine", "limit_tol", "force_tol"},
    "path": {"waypoints", "trajectory", "gridpoints"},
    "initial_guess": {"result"},
}


#: [objective] keys beside the terms' weights.
_OBJECTIVE_KEYS = {"force_weights", "compatibility"}


class _Reader(TableReader):
    """TableReader with the problem file's vectors and integer ranges."""

    def integer(self, key: str, value: Any, lo: int, hi: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(key, value, "expected an integer")
        if not lo <= value <= hi:
            self.fail(key, value, f"must be between {lo} and {hi}")
        return int(value)

    def vec(
        self, key: str, value: Any, size: int, positive: bool = False, scalar_ok: bool = False
    ) -> np.ndarray:
        """A list of ``size`` numbers (or one number for all, where scalar_ok)."""
        if scalar_ok and not isinstance(value, list):
            x = self.number(key, value, positive=positive)
            return np.full(size, x)
        if not isinstance(value, list) or len(value) != size:
            self.fail(
                key,
                value,
                f"expected a list of {size} numbers" + (" or a number" if scalar_ok else ""),
            )
        return np.array([self.number(key, v, positive=positive) for v in value])


def load_problem(path: str | Path) -> Problem:
    """Read, validate and build the Problem of a problem file (ConfigError if bad).

    This reads and type-checks the keys; the Problem checks itself on construction
    (ranges, poses, solver options: ``pmplan.planning.validate``).
    """
    path = Path(path)
    known = {"limits": limit_keys(), "objective": set(OBJECTIVE_TERMS) | _OBJECTIVE_KEYS}
    rd = _Reader(path, {**_SECTIONS, **known})
    data = read_toml(path, "problem")
    for key in data:
        if key not in _TOP:
            rd.fail(key, data[key], f"unknown key (known: {', '.join(sorted(_TOP))})")
    robot = _robot(rd, data, path)
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            rd.fail(key, data[key], "expected a string")
    name = data.get("name", path.stem)
    why = check_file_name(name)
    if why:
        rd.fail("name", name, f"{why} (it names the result directory)")

    horizon = _horizon(rd, rd.table(data, "horizon"))
    limits = _limits(rd, rd.table(data, "limits"), robot)
    objective_table = rd.table(data, "objective")
    objective, weights = _objective(rd, objective_table, horizon, robot.mechanism.m)
    compat = objective_table.get("compatibility", DEFAULT_COMPATIBILITY)
    if compat not in ("energy", "paper"):
        rd.fail("objective.compatibility", compat, 'expected "energy" or "paper"')
    transcription = _transcription(rd, rd.table(data, "transcription"), data.get("ipopt", {}))
    verify = _verify(rd, rd.table(data, "verify"))
    path_obj, gridpoints = _path(rd, rd.table(data, "path"), path, robot)
    start = _boundary(rd, rd.table(data, "start"), "start", path_obj, 0.0, robot)
    end = _boundary(rd, rd.table(data, "end"), "end", path_obj, 1.0, robot)
    if path_obj is not None and "time" in objective and not horizon.free:
        rd.fail("horizon.duration", horizon.duration, 'a time objective needs duration = "free"')
    return Problem(
        compatibility=compat,
        robot=robot,
        start=start,
        end=end,
        horizon=horizon,
        objective=objective,
        limits=limits,
        force_weights=weights,
        transcription=transcription,
        verify=verify,
        path=path_obj,
        gridpoints=gridpoints,
        name=name,
        source=str(path),
        initial_guess=_initial_guess(rd, rd.table(data, "initial_guess"), path),
        design=_design(rd, data.get("design")),
    )


def _design(rd: _Reader, t: Any) -> Design | None:
    """[design]: robot-file key = [lower, upper] [SI] (keys and ranges checked by the
    Problem: pmplan.planning.validate)."""
    if t is None:
        return None
    if not isinstance(t, dict):
        rd.fail("design", t, "expected a table of robot-file key = [lower, upper]")
    bounds = []
    for key, value in t.items():
        if not isinstance(value, list) or len(value) != 2:
            rd.fail(f'design."{key}"', value, "expected [lower, upper] (SI: m, kg)")
        bounds.append([rd.number(f'design."{key}"', v) for v in value])
    arr = np.asarray(bounds, float).reshape(-1, 2)
    return Design(tuple(t), arr[:, 0], arr[:, 1])


def _robot(rd: _Reader, data: dict[str, Any], path: Path) -> Robot:
    """The robot the file names (a preset or a file relative to the problem file)."""
    if "robot" not in data:
        rd.fail(
            "robot",
            None,
            "missing key: a preset name or the robot file, relative to the problem file",
        )
    if not isinstance(data["robot"], str) or not data["robot"]:
        rd.fail("robot", data["robot"], "expected a file name or a preset name (string)")
    robot_path = Path(os.path.abspath(robot_file(data["robot"], base=path.parent)))
    if not (robot_path.exists() or robot_path.is_symlink()):
        rd.fail(
            "robot",
            data["robot"],
            f"no such robot file ({robot_path}) and no preset of that name ({', '.join(PRESETS)})",
        )
    return Robot.from_file(robot_path)


def _horizon(rd: _Reader, t: dict) -> Horizon:
    dur = t.get("duration", 0.5)
    if dur == "free":
        lower = rd.number("horizon.lower", t.get("lower", 0.01), positive=True)
        upper = rd.number("horizon.upper", t.get("upper", 10.0), positive=True)
        if not lower < upper:
            rd.fail("horizon.upper", upper, f"must exceed horizon.lower = {lower}")
        guess = rd.number("horizon.guess", t.get("guess", min(max(0.5, lower), upper)), True)
        if not lower <= guess <= upper:
            rd.fail("horizon.guess", guess, f"must lie in [{lower}, {upper}]")
        return Horizon(duration=None, lower=lower, upper=upper, guess=guess)
    if isinstance(dur, str):
        rd.fail("horizon.duration", dur, 'expected a duration [s] or "free"')
    for key in ("lower", "upper", "guess"):
        if key in t:
            rd.fail(f"horizon.{key}", t[key], 'only with duration = "free"')
    return Horizon(duration=rd.number("horizon.duration", dur, positive=True))


def _limits(rd: _Reader, t: dict, robot: Robot) -> Limits:
    """The [limits] table, each limit's keys read by its class (``pmplan.planning.limits``;
    the workspace box and the strokes default to the robot file's); the values of
    registered limits beyond Limits' fields go to Limits.extra."""
    values: dict[str, Any] = {}
    for limit in LIMITS:
        values.update(limit.read(rd, t, robot))
    fields = set(Limits.__dataclass_fields__) - {"extra"}
    extra = {k: v for k, v in values.items() if k not in fields}
    return Limits(**{k: v for k, v in values.items() if k in fields}, extra=extra)


def _objective(
    rd: _Reader, t: dict[str, Any], horizon: Horizon, m: int
) -> tuple[dict[str, float], np.ndarray]:
    """The [objective] weights and the force weights (m,)."""
    weights = (
        rd.vec("objective.force_weights", t["force_weights"], m, positive=True)
        if "force_weights" in t
        else np.ones(m)
    )
    obj = {}
    for key in OBJECTIVE_TERMS:
        if key in t:
            w = rd.number(f"objective.{key}", t[key], nonneg=True)
            if w > 0:
                obj[key] = w
    if not obj:
        rd.fail("objective", t, f"give a positive weight to one of: {', '.join(OBJECTIVE_TERMS)}")
    if "time" in obj and not horizon.free:
        rd.fail("objective.time", obj["time"], 'a time objective needs horizon.duration = "free"')
    return obj, weights


def _transcription(rd: _Reader, t: dict, ipopt: Any) -> TranscriptionOptions:
    scheme = t.get("scheme", "radau")
    if scheme not in ("radau", "legendre"):
        rd.fail("transcription.scheme", scheme, 'expected "radau" or "legendre"')
    if not isinstance(ipopt, dict):
        rd.fail("ipopt", ipopt, "expected a table of IPOPT options")
    for key, value in ipopt.items():
        if isinstance(value, bool) or not isinstance(value, int | float | str):
            rd.fail(f"ipopt.{key}", value, "expected a number or a string")
    mid = t.get("check_midpoints", False)
    if not isinstance(mid, bool):
        rd.fail("transcription.check_midpoints", mid, "expected true or false")
    lifted = t.get("lifted", False)
    if not isinstance(lifted, bool):
        rd.fail("transcription.lifted", lifted, "expected true or false")
    levels = _intervals(rd, t.get("intervals", 50))
    solver = t.get("solver", "auto")
    if not isinstance(solver, str) or solver not in BACKENDS:
        rd.fail("transcription.solver", solver, f"expected {backend_names()}")
    return TranscriptionOptions(
        solver=solver,
        check_midpoints=mid,
        lifted=lifted,
        intervals=levels[-1],
        continuation=tuple(levels[:-1]),
        degree=rd.integer("transcription.degree", t.get("degree", 3), 1, 9),
        scheme=scheme,
        ipopt=dict(ipopt),
    )


def _intervals(rd: _Reader, value: Any) -> list[int]:
    """transcription.intervals: a number, or increasing numbers (mesh continuation)."""
    key = "transcription.intervals"
    if not isinstance(value, list):
        return [rd.integer(key, value, MIN_INTERVALS, 2000)]
    levels = [rd.integer(key, v, MIN_INTERVALS, 2000) for v in value]
    if not levels or any(b <= a for a, b in zip(levels, levels[1:], strict=False)):
        rd.fail(key, value, "expected a number or a list of increasing numbers")
    return levels


def _initial_guess(rd: _Reader, t: dict, problem_path: Path) -> str | None:
    """initial_guess.result: a result directory or trajectory CSV, relative to the file."""
    if "result" not in t:
        return None
    if not isinstance(t["result"], str):
        rd.fail("initial_guess.result", t["result"], "expected a directory or file name")
    found = (problem_path.parent / t["result"]).resolve()
    if not found.exists():
        rd.fail("initial_guess.result", t["result"], f"no such result directory or file ({found})")
    return str(found)


def _verify(rd: _Reader, t: dict) -> VerifyOptions:
    return VerifyOptions(
        refine=rd.integer("verify.refine", t.get("refine", 10), 1, 100),
        limit_tol=rd.number("verify.limit_tol", t.get("limit_tol", 5e-3), nonneg=True),
        force_tol=rd.number("verify.force_tol", t.get("force_tol", 1e-2), nonneg=True),
    )


def _path(rd: _Reader, t: dict[str, Any], problem_path: Path, robot: Robot) -> tuple[Any, int]:
    """(GeometricPath or None, gridpoints) of the [path] table."""
    if not t:
        return None, 200
    gridpoints = rd.integer("path.gridpoints", t.get("gridpoints", 200), 2, 100000)
    has_w, has_t = "waypoints" in t, "trajectory" in t
    if has_w == has_t:
        rd.fail("path", sorted(t), "give exactly one of path.waypoints or path.trajectory")
    from pmplan.motion.path import GeometricPath  # no toppra: the geometric path only

    if has_w:
        wp = t["waypoints"]
        if not isinstance(wp, list) or len(wp) < 2:
            names = ", ".join(robot.mechanism.eta_names)
            rd.fail("path.waypoints", wp, f"expected a list of at least 2 poses [{names}]")
        n = robot.mechanism.n
        pts = np.array([rd.vec(f"path.waypoints[{i}]", p, n) for i, p in enumerate(wp)])
        try:
            return GeometricPath.from_waypoints(pts, metric=_metric(robot)), gridpoints
        except ValueError as exc:
            rd.fail("path.waypoints", pts.tolist(), str(exc))
    if not isinstance(t["trajectory"], str) or not t["trajectory"]:
        rd.fail("path.trajectory", t["trajectory"], "expected a file name (string)")
    from pmplan.io.csvfile import read_trajectory

    csv_path = Path(os.path.abspath(problem_path.parent / t["trajectory"]))
    traj = read_trajectory(csv_path, robot.mechanism.eta_names)
    check_trajectory_poses(robot, traj.eta, str(csv_path))
    try:
        return GeometricPath.from_trajectory(traj, metric=_metric(robot)), gridpoints
    except ValueError as exc:
        rd.fail("path.trajectory", t["trajectory"], str(exc))
    raise AssertionError("unreachable")  # pragma: no cover


def _metric(robot: Robot) -> np.ndarray:
    """The arc-length metric (n,) of the robot's eta (1 per m, ANGLE_LENGTH per rad)."""
    from pmplan.motion.path import metric_for_units

    return metric_for_units(tuple(c.unit for c in robot.mechanism.eta))


def _boundary(
    rd: _Reader, t: dict[str, Any], which: str, path_obj: Any, s: float, robot: Robot
) -> BoundaryState:
    """The start or end state (its pose from the path when a path problem omits it);
    the Problem checks it against the limits and the robot."""
    n = robot.mechanism.n
    if "eta" not in t:
        if path_obj is None:
            coords = ", ".join(f"{c.name} [{c.unit}]" for c in robot.mechanism.eta)
            rd.fail(f"{which}.eta", None, f"missing key: the pose ({coords})")
        eta = np.asarray(path_obj.eta(np.array([s]))[0], float)
    else:
        eta = rd.vec(f"{which}.eta", t["eta"], n)
    eta_d = rd.vec(f"{which}.eta_d", t["eta_d"], n) if "eta_d" in t else np.zeros(n)
    eta_dd = rd.vec(f"{which}.eta_dd", t["eta_dd"], n) if "eta_dd" in t else np.zeros(n)
    return BoundaryState(eta=eta, eta_d=eta_d, eta_dd=eta_dd)
