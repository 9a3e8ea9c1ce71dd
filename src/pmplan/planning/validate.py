"""Validation of a ``Problem``: run on construction (``Problem.__post_init__``), so a
problem built in code or by ``dataclasses.replace`` is checked exactly as one read
from a file.

Every error is a ConfigError naming the problem's source (its file, or "<memory>"),
the key as a problem file spells it ("limits.f_max", "start.eta") and the value.
Checked: types, shapes and finiteness of every number; ranges (durations within
[MIN_DURATION, MAX_DURATION] s, intervals >= MIN_INTERVALS, ...); the objective's
terms; the solver options against the solver's own option list; the boundary poses
(inside the eta box, reachable, regular, and inside reach_margin and singular_margin:
found here rather than by the solver); a path inside every geometric limit; limits
the transcription cannot enforce (eta_ddd_max along a path) are refused.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, NoReturn

import numpy as np

from pmplan.errors import ConfigError, PoseError
from pmplan.io.files import check_file_name
from pmplan.planning.backends import BACKENDS, backend_names, get_backend
from pmplan.planning.objective import active_terms, needs_deformation
from pmplan.planning.solver_options import SolverOptionError

if TYPE_CHECKING:
    from pmplan.planning.problem import Limits, Problem

__all__ = ["MAX_DURATION", "MIN_DURATION", "MIN_INTERVALS", "validate_problem"]

#: Shortest and longest duration [s] (horizon.duration, lower, upper, guess).
MIN_DURATION, MAX_DURATION = 1e-3, 1e3
#: Fewest collocation intervals: the three end conditions per coordinate (eta, eta_d,
#: eta_dd) need three jerk pieces; with two every problem is over-constrained.
MIN_INTERVALS, MAX_INTERVALS = 3, 2000
#: The largest magnitude of any limit or boundary value [SI] (beyond it: not SI units).
MAX_MAGNITUDE = 1e9
#: Path samples per gridpoint interval on which the path's geometric limits are checked.
PATH_CHECK_SAMPLES = 2001
COMPATIBILITIES = ("energy", "paper")


class _Check:
    def __init__(self, source: str):
        self.source = source

    def fail(self, key: str, value: Any, reason: str) -> NoReturn:
        raise ConfigError(self.source, key, _shown(value), reason)

    def number(
        self,
        key: str,
        value: Any,
        lo: float = -MAX_MAGNITUDE,
        hi: float = MAX_MAGNITUDE,
        positive: bool = False,
    ) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float | np.number):
            self.fail(key, value, "expected a number")
        x = float(value)
        if not math.isfinite(x):
            self.fail(key, value, "expected a finite number")
        if positive and x <= 0:
            self.fail(key, value, "must be positive")
        if not lo <= x <= hi:
            self.fail(key, value, f"must lie in [{lo:g}, {hi:g}]")
        return x

    def integer(self, key: str, value: Any, lo: int, hi: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int | np.integer):
            self.fail(key, value, "expected an integer")
        if not lo <= int(value) <= hi:
            self.fail(key, value, f"must be between {lo} and {hi}")
        return int(value)

    def vec(
        self, key: str, value: Any, size: int, positive: bool = False, optional: bool = False
    ) -> None:
        if value is None and optional:
            return
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            self.fail(key, value, f"expected {size} numbers")
        if arr.shape != (size,):
            self.fail(key, value, f"expected {size} numbers")
        for v in arr:
            self.number(key, v, positive=positive)


def _shown(value: Any) -> Any:
    return value.tolist() if isinstance(value, np.ndarray) else value


def validate_problem(p: Problem) -> None:
    """ConfigError for the first thing wrong with ``p`` (module docstring)."""
    from pmplan.model.robot import Robot

    c = _Check(p.source)
    if not isinstance(p.robot, Robot):
        c.fail("robot", type(p.robot).__name__, "expected a pmplan Robot")
    why = check_file_name(p.name)
    if why:
        c.fail("name", p.name, f"{why} (it names the result directory)")
    _check_horizon(c, p)
    _check_objective(c, p)
    _check_limits(c, p.limits, p.robot.mechanism)
    _check_transcription(c, p)
    get_backend(p.transcription.solver).check_problem(c, p)  # e.g. "condensed": fixed T
    c.number("verify.limit_tol", p.verify.limit_tol, lo=0.0, hi=1.0)
    c.number("verify.force_tol", p.verify.force_tol, lo=0.0, hi=1.0)
    c.integer("verify.refine", p.verify.refine, 1, 100)
    c.integer("path.gridpoints", p.gridpoints, 2, 100000)
    if p.compatibility not in COMPATIBILITIES:
        c.fail("objective.compatibility", p.compatibility, 'expected "energy" or "paper"')
    for which in ("start", "end"):
        b = getattr(p, which)
        for part in ("eta", "eta_d", "eta_dd"):
            c.vec(f"{which}.{part}", getattr(b, part), p.robot.mechanism.n)
    if p.path is not None:
        _check_path(c, p)
    for which in ("start", "end"):
        _check_pose(c, p, which)
    from pmplan.planning.limits import LIMITS

    for limit in LIMITS:  # e.g. f_max below a boundary pose's static force
        limit.check_problem(c, p)
    _check_compatibility(c, p)
    _check_design(c, p)


def _check_design(c: _Check, p: Problem) -> None:
    """[design]: the mechanism's design keys, each once, lower < upper within the robot
    file's range, a guess within the bounds; solvers and objectives that cannot take it
    refused."""
    from pmplan.mechanisms.files import RANGES

    DESIGN_KEYS = p.robot.mechanism.design_keys

    d = p.design
    if d is None:
        return
    if not d.keys:
        c.fail("design", {}, "expected at least one robot-file key = [lower, upper]")
    k = len(d.keys)
    for name in ("lower", "upper"):
        if np.asarray(getattr(d, name), float).shape != (k,):
            c.fail(f"design.{name}", getattr(d, name), f"expected {k} numbers (one per key)")
    if d.guess is not None and np.asarray(d.guess, float).shape != (k,):
        c.fail("design.guess", d.guess, f"expected {k} numbers (one per key)")
    for j, key in enumerate(d.keys):
        if key not in DESIGN_KEYS:
            c.fail(
                f"design.{key}",
                key,
                f"unknown design key of the {p.robot.mechanism.title} "
                f"(known: {', '.join(DESIGN_KEYS)})",
            )
        if key in d.keys[:j]:
            c.fail(f"design.{key}", key, "given twice")
        lo_r, hi_r, unit = RANGES["length" if DESIGN_KEYS[key] == "m" else "mass"]
        lo = c.number(f'design."{key}"[0]', d.lower[j], lo=lo_r, hi=hi_r)
        hi = c.number(f'design."{key}"[1]', d.upper[j], lo=lo_r, hi=hi_r)
        if not lo < hi:
            c.fail(f'design."{key}"', [lo, hi], f"expected [lower, upper] [{unit}], lower < upper")
        if d.guess is not None:
            c.number(f"design.guess ({key})", d.guess[j], lo=lo, hi=hi)
    get_backend(p.transcription.solver).check_problem(c, p)
    for term in active_terms(p.objective):
        if term.needs_deformation:
            c.fail(f"objective.{term.key}", p.objective[term.key], "not available with [design]")


def _check_horizon(c: _Check, p: Problem) -> None:
    h = p.horizon
    rng = {"lo": MIN_DURATION, "hi": MAX_DURATION}
    if h.duration is not None:
        c.number("horizon.duration", h.duration, positive=True, **rng)
        return
    lower = c.number("horizon.lower", h.lower, positive=True, **rng)
    upper = c.number("horizon.upper", h.upper, positive=True, **rng)
    if not lower < upper:
        c.fail("horizon.upper", upper, f"must exceed horizon.lower = {lower}")
    guess = c.number("horizon.guess", h.guess, positive=True, **rng)
    if not lower <= guess <= upper:
        c.fail("horizon.guess", guess, f"must lie in [{lower}, {upper}]")


def _check_objective(c: _Check, p: Problem) -> None:
    from pmplan.planning.problem import OBJECTIVE_TERMS

    if not isinstance(p.objective, dict):
        c.fail("objective", p.objective, "expected a table of weights")
    for key, w in p.objective.items():
        if key not in OBJECTIVE_TERMS:
            c.fail(f"objective.{key}", w, f"unknown term (known: {', '.join(OBJECTIVE_TERMS)})")
        c.number(f"objective.{key}", w, lo=0.0)
    if not any(w > 0 for w in p.objective.values()):
        c.fail(
            "objective",
            p.objective,
            f"give a positive weight to one of: {', '.join(OBJECTIVE_TERMS)}",
        )
    mech = p.robot.mechanism
    for term in active_terms(p.objective):
        if term.needs_deformation and not mech.over_constrained:
            c.fail(
                f"objective.{term.key}",
                p.objective[term.key],
                f"the {mech.title} ({mech.name}) is not over-constrained: it has no "
                "compatible deformation to minimize",
            )
    if p.objective.get("time", 0) > 0 and not p.horizon.free:
        c.fail("objective.time", p.objective["time"], 'a time objective needs duration = "free"')
    c.vec("objective.force_weights", p.force_weights, p.robot.mechanism.m, positive=True)


def _check_limits(c: _Check, lim: Limits, mech: Any) -> None:
    """The limits' sizes (eta's n, the actuators' m) and values, each by its class
    (``pmplan.planning.limits``); Limits.extra holds registered limits' keys only."""
    from pmplan.planning.limits import LIMITS, limit_keys

    if not isinstance(lim.extra, dict):
        c.fail("limits.extra", lim.extra, "expected a dict of [limits] key: value")
    for key, value in lim.extra.items():
        if key not in limit_keys() or key in type(lim).__dataclass_fields__:
            known = ", ".join(sorted(limit_keys()))
            c.fail(f"limits.{key}", value, f"unknown limit (known: {known})")
    for limit in LIMITS:
        limit.check(c, lim, mech)


def _check_transcription(c: _Check, p: Problem) -> None:
    t = p.transcription
    c.integer("transcription.intervals", t.intervals, MIN_INTERVALS, MAX_INTERVALS)
    c.integer("transcription.degree", t.degree, 1, 9)
    if t.scheme not in ("radau", "legendre"):
        c.fail("transcription.scheme", t.scheme, 'expected "radau" or "legendre"')
    if not isinstance(t.check_midpoints, bool):
        c.fail("transcription.check_midpoints", t.check_midpoints, "expected true or false")
    if not isinstance(getattr(t, "lifted", False), bool):
        c.fail("transcription.lifted", t.lifted, "expected true or false")
    solver = str(getattr(t, "solver", "auto"))
    if solver not in BACKENDS:
        c.fail("transcription.solver", solver, f"expected {backend_names()}")
    options = getattr(t, "ipopt", {})
    if not isinstance(options, dict):
        c.fail(solver, options, f"expected a table of {solver} options")
    try:
        get_backend(solver).check_options(options)
    except SolverOptionError as exc:
        c.fail(f"ipopt.{exc.key}", exc.value, exc.reason)  # the [ipopt] table


def _check_path(c: _Check, p: Problem) -> None:
    """The path's geometric limits along all of it (they do not depend on the timing)."""
    s = np.linspace(0.0, 1.0, PATH_CHECK_SAMPLES)
    eta = np.asarray(p.path.eta(s), float)
    lim = p.limits
    for k in np.flatnonzero(
        np.any((eta < lim.eta_lower - 1e-12) | (eta > lim.eta_upper + 1e-12), axis=1)
    )[:1]:
        c.fail(
            "path",
            f"s = {s[k]:.4f}, eta = {eta[k].tolist()}",
            "leaves the box "
            f"[limits.eta_lower, eta_upper] = [{_shown(lim.eta_lower)}, {_shown(lim.eta_upper)}]",
        )
    _check_poses_along(c, p, "path", s, eta)


def _check_poses_along(c: _Check, p: Problem, key: str, s: np.ndarray, eta: np.ndarray) -> None:
    """Reachability and regularity at the poses eta (N, n) along s (N,), then each limit's
    ``check_poses`` (margins, strokes)."""
    robot = p.robot
    try:
        robot.check_poses(eta)
    except PoseError as exc:
        k = int(np.argmin(np.linalg.norm(eta - np.asarray(exc.eta, float), axis=1)))
        c.fail(key, f"s = {s[k]:.4f}, eta = {eta[k].tolist()}", exc.reason)
    from pmplan.planning.limits import LIMITS

    ik = robot.fn.ik(eta=eta.T)
    outputs = {
        "q": np.asarray(ik["q"]).T,
        "reach_margin": np.asarray(ik["reach_margin"]).T,
        "det_n": np.asarray(ik["det_Jq"]).ravel() / float(robot.mechanism.det_scale(robot.params)),
    }
    for limit in LIMITS:
        limit.check_poses(c, p, key, eta, outputs)


def _check_pose(c: _Check, p: Problem, which: str) -> None:
    b = getattr(p, which)
    eta = np.asarray(b.eta, float)
    lim = p.limits
    if np.any(eta < lim.eta_lower - 1e-12) or np.any(eta > lim.eta_upper + 1e-12):
        c.fail(
            f"{which}.eta",
            eta,
            f"outside the workspace box [{_shown(lim.eta_lower)}, {_shown(lim.eta_upper)}]",
        )
    if p.path is not None:
        if np.any(b.eta_d) or np.any(b.eta_dd):
            c.fail(f"{which}.eta_d", b.eta_d, "a path problem starts and ends at rest")
        on = np.asarray(p.path.eta(np.array([0.0 if which == "start" else 1.0]))[0], float)
        if not np.allclose(eta, on, atol=1e-9):
            c.fail(f"{which}.eta", eta, f"differs from the path's {which} {on.tolist()}")
        return
    start = np.asarray(p.start.eta, float)
    try:
        p.robot.check_poses(eta)
    except PoseError as exc:
        c.fail(f"{which}.eta", eta, exc.reason)
    _check_poses_along(c, p, f"{which}.eta", np.zeros(2), np.vstack([start, eta]))


def _check_compatibility(c: _Check, p: Problem) -> None:
    if p.compatibility != "paper" or not needs_deformation(p.objective):
        return
    from pmplan.analysis.reactions import deformation_point_function

    fn = deformation_point_function(p.robot, "paper")
    dets = [float(fn(b.eta, b.eta_d, b.eta_dd)[1]) for b in (p.start, p.end)]
    if dets[0] * dets[1] <= 0:
        c.fail(
            "objective.compatibility",
            p.compatibility,
            "the paper's compatibility "
            f"conditions are singular between the start and end poses (their determinant "
            f"goes from {dets[0]:.3g} to {dets[1]:.3g}): no trajectory avoids the pole; use "
            '"energy"',
        )


def check_trajectory_poses(robot: Any, eta: np.ndarray, source: str) -> None:
    """ConfigError naming ``source`` (a file), the data row (1-based) and the pose, for
    the first row of eta (N, n) [SI] that is unreachable or singular."""
    eta = np.asarray(eta, float)
    try:
        robot.check_poses(eta)
    except PoseError as exc:
        k = int(np.argmin(np.linalg.norm(eta - np.asarray(exc.eta, float), axis=1)))
        raise ConfigError(source, f"eta (data row {k + 1})", eta[k].tolist(), exc.reason) from None
