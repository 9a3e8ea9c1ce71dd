"""The planner's limits: one class per limit, and the registry the planner iterates.

A ``Limit`` knows everything about one bound on the motion:

- its problem-file keys in ``[limits]`` and their sizes (``"m"``: one per actuator,
  ``"n"``: one per coordinate of eta, ``None``: one number), how they are read
  (``read``, defaults from the robot file) and validated (``check``; against the
  boundary poses and the path, ``check_poses`` and ``check_problem``);
- its NLP constraint block on the model's named outputs at the NLP's points
  (``add_rows``: pts["f"], pts["q"], pts["q_d"], pts["reach_margin"], pts["det_n"],
  each (rows, n_pts) [SI]), scaled by the limit so that every row is of order one;
- where it bounds the decision variables themselves rather than adding rows, those
  bounds (``state_bounds``: on the chain state (eta, eta_d, eta_dd) without a path;
  ``jerk_bound``: on the control), which ``guess.state_bounds`` and
  ``guess.jerk_limit`` intersect over the registry;
- its dense verification check (``violations``: the largest excess over the limit,
  relative to it, on the dense grid of a ``DenseSample``);
- where it has one, its retiming form (``retime_key``: the ``RetimeLimits`` field that
  TOPP-RA enforces).

``LIMITS`` holds one instance per limit, in the order of the NLP's constraint blocks;
``problem_file``, ``validate``, ``constraints`` and ``planner.verify`` iterate it. The
values of the limits shipped here are the named fields of ``Limits``; a limit
registered from outside (``register_limit``) keeps its values in ``Limits.extra``
under its keys. Adding a limit: subclass ``Limit``, then ``register_limit(MyLimit())``
(docs/limits.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from pmplan.planning.chain import CHAIN

if TYPE_CHECKING:
    import casadi as ca

    from pmplan.mechanisms.base import Mechanism
    from pmplan.model.robot import Robot
    from pmplan.planning.layout import Constraints
    from pmplan.planning.problem import Limits, Problem

__all__ = [
    "LIMITS",
    "DenseSample",
    "Limit",
    "excess",
    "limit_keys",
    "register_limit",
    "retime_values",
]


@dataclass(frozen=True)
class DenseSample:
    """A solution on the dense verification grid (K samples).

    t (K,) [s]; eta, eta_d, eta_dd (K, n) [SI]; outputs: the model's outputs by name,
    each (K, rows) [SI]: "f" [N], "q" [m], "q_d" [m/s], "reach_margin" [-] (K, r),
    "det_n" (K,) [-]; jerk (n_chain, N): the NLP's piecewise-constant control [SI/s^3]."""

    t: np.ndarray
    eta: np.ndarray
    eta_d: np.ndarray
    eta_dd: np.ndarray
    outputs: dict[str, np.ndarray]
    jerk: np.ndarray


def excess(over: np.ndarray, scale: np.ndarray | float) -> float:
    """max(0, max(over / scale)): the largest relative excess over a limit [-]."""
    return float(max(0.0, np.max(np.asarray(over) / scale)))


class Limit:
    """One limit. Subclasses set ``name`` (the limit's name, also its NLP block and
    verification entry unless they say otherwise), ``keys`` ({problem-file key in
    [limits]: its size, "m", "n" or None for a number}), ``doc`` (what it bounds, with
    units) and override what differs from the defaults below (a positive vector or a
    non-negative number per key; no NLP rows; no verification)."""

    name: ClassVar[str] = ""
    keys: ClassVar[dict[str, str | None]] = {}
    doc: ClassVar[str] = ""
    #: Also enforced halfway between collocation points with check_midpoints.
    midpoints: ClassVar[bool] = False
    #: The RetimeLimits field of its retiming form (None: TOPP-RA does not enforce it).
    retime_key: ClassVar[str | None] = None

    # -- values --------------------------------------------------------------------
    @staticmethod
    def value(limits: Limits, key: str) -> Any:
        """The value of ``key``: the field of Limits, or Limits.extra's entry (None: unset)."""
        if key in type(limits).__dataclass_fields__ and key != "extra":
            return getattr(limits, key)
        return limits.extra.get(key)

    def is_set(self, limits: Limits) -> bool:
        """Whether any of the limit's keys has a value."""
        return any(self.value(limits, k) is not None for k in self.keys)

    @staticmethod
    def size(spec: str | None, mech: Mechanism) -> int:
        """The number of values of a key of size ``spec`` for ``mech``."""
        return {"m": mech.m, "n": mech.n}[spec] if spec is not None else 1

    # -- problem files and validation ------------------------------------------------
    def read(self, rd: Any, table: dict[str, Any], robot: Robot) -> dict[str, Any]:
        """{key: value [SI]} of the keys given in the [limits] table; rd: the problem
        file's reader (``vec``, ``number``, ``fail`` naming file, key and value)."""
        out: dict[str, Any] = {}
        for key, spec in self.keys.items():
            if key not in table:
                continue
            if spec is None:
                out[key] = rd.number(f"limits.{key}", table[key], nonneg=True)
            else:
                n = self.size(spec, robot.mechanism)
                out[key] = rd.vec(f"limits.{key}", table[key], n, positive=True, scalar_ok=True)
        return out

    def check(self, c: Any, limits: Limits, mech: Mechanism) -> None:
        """ConfigError (through c.fail) for a value of the wrong size or range."""
        for key, spec in self.keys.items():
            v = self.value(limits, key)
            if spec is None:
                if v is not None:
                    c.number(f"limits.{key}", v, lo=0.0)
            else:
                c.vec(f"limits.{key}", v, self.size(spec, mech), positive=True, optional=True)

    def check_poses(
        self, c: Any, problem: Problem, key: str, eta: np.ndarray, ik: dict[str, np.ndarray]
    ) -> None:
        """ConfigError if a pose the motion must pass (a boundary pose, the path: eta
        (K, n)) breaks the limit; ik: the model's outputs there, (K, rows) by name
        ("q", "reach_margin", "det_n"); key: what the poses are ("start.eta", "path")."""

    def check_problem(self, c: Any, problem: Problem) -> None:
        """ConfigError if the limit cannot hold for this problem at all (e.g. below
        the static force of a boundary pose), or cannot be enforced by the transcription."""

    # -- the NLP and the verification -------------------------------------------------
    def add_rows(
        self, cons: Constraints, problem: Problem, pts: dict[str, ca.MX], E: ca.MX, Ed: ca.MX
    ) -> None:
        """Append the limit's block(s) to cons: pts: the model's outputs (rows, n_pts)
        [SI] by name; E, Ed (n, n_pts): eta and eta_d at the points."""

    def state_bounds(self, problem: Problem) -> tuple[np.ndarray, np.ndarray] | None:
        """(lo, hi) (CHAIN n,) [SI] on the chain state (eta, eta_d, eta_dd) at every point,
        for a problem without a path (inf where unbounded); None: no such bounds."""
        return None

    def jerk_bound(self, problem: Problem) -> np.ndarray | None:
        """|eta_ddd| bound (n,) [SI per s^3] on the control, for a problem without a
        path; None: no such bound."""
        return None

    def violations(self, problem: Problem, s: DenseSample) -> dict[str, float]:
        """{name: largest relative excess [-]} on the dense grid (``excess``); empty
        when the limit is unset."""
        return {}


def _chain_rows(
    problem: Problem, derivative: int, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) (CHAIN n,) bounding only the ``derivative``-th block (0: eta, 1: eta_d)."""
    n = problem.robot.mechanism.n
    los, his = np.full((CHAIN, n), -np.inf), np.full((CHAIN, n), np.inf)
    los[derivative], his[derivative] = lo, hi
    return los.ravel(), his.ravel()


def _vec(v: Any) -> np.ndarray:
    return np.asarray(v, float)


class ForceLimit(Limit):
    """|f_i| <= f_max_i [N] (m,): f_max / f in [-1, 1] at every point."""

    name = "f_max"
    keys = {"f_max": "m"}
    doc = "|f_i| <= f_max_i, actuator forces [N]"
    midpoints = True
    retime_key = "f_max"

    def check_problem(self, c: Any, problem: Problem) -> None:
        """Below the static force of a boundary pose at rest: no trajectory exists."""
        f_max = problem.limits.f_max
        if f_max is None:
            return
        for which in ("start", "end"):
            b = getattr(problem, which)
            if not np.any(b.eta_d) and not np.any(b.eta_dd):
                fs = problem.robot.static_forces(_vec(b.eta))
                if np.any(np.abs(fs) > f_max):
                    c.fail(
                        "limits.f_max",
                        f_max,
                        f"below the static force "
                        f"{np.round(fs, 2).tolist()} N that holds the {which} pose at rest: "
                        "no trajectory exists",
                    )

    def add_rows(
        self, cons: Constraints, problem: Problem, pts: dict[str, ca.MX], E: ca.MX, Ed: ca.MX
    ) -> None:
        if problem.limits.f_max is not None:
            fm = _vec(problem.limits.f_max)[:, None]
            cons.add("f_max", pts["f"] / fm, -1.0, 1.0, "f / f_max")

    def violations(self, problem: Problem, s: DenseSample) -> dict[str, float]:
        fm = problem.limits.f_max
        return {} if fm is None else {"f_max": excess(np.abs(s.outputs["f"]) - fm, fm)}


class StrokeLimit(Limit):
    """q_lower_i <= q_i <= q_upper_i [m] (m,), defaults: the robot file's strokes."""

    name = "q_stroke"
    keys = {"q_lower": "m", "q_upper": "m"}
    doc = "q_lower_i <= q_i <= q_upper_i, actuator strokes [m]"

    def read(self, rd: Any, table: dict[str, Any], robot: Robot) -> dict[str, Any]:
        m = robot.mechanism.m
        strokes = getattr(robot.params, "strokes", None)
        out: dict[str, Any] = {}
        for i, key in enumerate(("q_lower", "q_upper")):
            if key in table:
                out[key] = rd.vec(f"limits.{key}", table[key], m, scalar_ok=True)
            else:
                out[key] = None if strokes is None else np.full(m, strokes[i])
        lo, hi = out["q_lower"], out["q_upper"]
        if lo is not None and hi is not None and not np.all(lo < hi):
            rd.fail("limits.q_upper", hi.tolist(), f"must exceed q_lower = {lo.tolist()}")
        return out

    def check(self, c: Any, limits: Limits, mech: Mechanism) -> None:
        c.vec("limits.q_lower", limits.q_lower, mech.m, optional=True)
        c.vec("limits.q_upper", limits.q_upper, mech.m, optional=True)
        if limits.q_lower is not None and limits.q_upper is not None:
            if not np.all(_vec(limits.q_lower) < _vec(limits.q_upper)):
                lo = _vec(limits.q_lower).tolist()
                c.fail("limits.q_upper", limits.q_upper, f"must exceed q_lower = {lo}")

    def check_poses(
        self, c: Any, problem: Problem, key: str, eta: np.ndarray, ik: dict[str, np.ndarray]
    ) -> None:
        q = ik["q"]
        lim = problem.limits
        for name, stroke, sgn in (("q_lower", lim.q_lower, -1.0), ("q_upper", lim.q_upper, 1.0)):
            if stroke is not None:
                bad = np.flatnonzero(np.any(sgn * (q - _vec(stroke)) > 1e-12, axis=1))
                if bad.size:
                    k = int(bad[0])
                    c.fail(
                        f"limits.{name}",
                        stroke,
                        f"{key} at eta = {eta[k].tolist()} needs "
                        f"q = {q[k].tolist()} m, beyond the stroke",
                    )

    def add_rows(
        self, cons: Constraints, problem: Problem, pts: dict[str, ca.MX], E: ca.MX, Ed: ca.MX
    ) -> None:
        lim = problem.limits
        if lim.q_lower is None and lim.q_upper is None:
            return
        m = problem.robot.mechanism.m
        lo = _vec(lim.q_lower if lim.q_lower is not None else np.full(m, -np.inf))[:, None]
        hi = _vec(lim.q_upper if lim.q_upper is not None else np.full(m, np.inf))[:, None]
        cons.add("q_stroke", pts["q"], lo, hi, "q [m] within the strokes")

    def violations(self, problem: Problem, s: DenseSample) -> dict[str, float]:
        lim, q = problem.limits, s.outputs["q"]
        stroke = np.ptp(q, axis=0) + 1e-3  # relative to the stroke used (+1 mm) [m]
        out = {}
        if lim.q_lower is not None:
            out["q_lower"] = excess(lim.q_lower - q, stroke)
        if lim.q_upper is not None:
            out["q_upper"] = excess(q - lim.q_upper, stroke)
        return out


class ActuatorSpeedLimit(Limit):
    """|q_d_i| <= q_d_max_i [m/s] (m,)."""

    name = "q_d_max"
    keys = {"q_d_max": "m"}
    doc = "|q_i_d| <= q_d_max_i, actuator speeds [m/s]"
    midpoints = True
    retime_key = "q_d_max"

    def add_rows(
        self, cons: Constraints, problem: Problem, pts: dict[str, ca.MX], E: ca.MX, Ed: ca.MX
    ) -> None:
        if problem.limits.q_d_max is not None:
            qm = _vec(problem.limits.q_d_max)[:, None]
            cons.add("q_d_max", pts["q_d"] / qm, -1.0, 1.0, "q_d / q_d_max")

    def violations(self, problem: Problem, s: DenseSample) -> dict[str, float]:
        qm = problem.limits.q_d_max
        return {} if qm is None else {"q_d_max": excess(np.abs(s.outputs["q_d"]) - qm, qm)}


#: How far below its bound a boundary or path pose's margin may lie and still be accepted
#: [-]: a co-design optimum rides the margin to the solver's tolerance (codesign_min_time's
#: optimal robot has its end pose's reach margin at 0.05 - 1e-9), and its replay must load.
MARGIN_SLACK = 1e-7


class _MarginLimit(Limit):
    """A lower bound on a margin at every point (0: no bound but the edge itself)."""

    what: ClassVar[str] = ""

    def check(self, c: Any, limits: Limits, mech: Mechanism) -> None:
        c.number(f"limits.{self.name}", getattr(limits, self.name), lo=0.0, hi=0.99)

    def margin(self, problem: Problem, outputs: dict[str, np.ndarray]) -> np.ndarray:
        """The margin (K, r) or (K,) [-] from the outputs (K, rows) by name."""
        raise NotImplementedError

    def check_poses(
        self, c: Any, problem: Problem, key: str, eta: np.ndarray, ik: dict[str, np.ndarray]
    ) -> None:
        bound = getattr(problem.limits, self.name)
        values = self.margin(problem, ik)
        values = values.min(axis=1) if values.ndim == 2 else values
        bad = np.flatnonzero(values < bound - MARGIN_SLACK)
        if bad.size:
            k = int(bad[0])
            c.fail(
                f"limits.{self.name}",
                bound,
                f"{key} at eta = {eta[k].tolist()} has {self.what} {values[k]:.4g}, "
                "below the margin: no trajectory exists",
            )

    def violations(self, problem: Problem, s: DenseSample) -> dict[str, float]:
        bound = getattr(problem.limits, self.name)
        if not bound > 0:
            return {}
        return {self.name: excess(bound - self.margin(problem, s.outputs), bound)}


class ReachLimit(_MarginLimit):
    """The mechanism's reach margins >= reach_margin [-] (0: the edge of the reachable set)."""

    name = "reach_margin"
    keys = {"reach_margin": None}
    doc = "the mechanism's reach margins >= reach_margin [-]"
    what = "reach margin"

    def margin(self, problem: Problem, outputs: dict[str, np.ndarray]) -> np.ndarray:
        return outputs["reach_margin"]

    def add_rows(
        self, cons: Constraints, problem: Problem, pts: dict[str, ca.MX], E: ca.MX, Ed: ca.MX
    ) -> None:
        lo = problem.limits.reach_margin
        cons.add("reach_margin", pts["reach_margin"], lo, np.inf, "reach margins")


class SingularityLimit(_MarginLimit):
    """sign(det_n(start)) det_n >= singular_margin [-], det_n = det(J_q diag(1 / eta_scale))."""

    name = "singular_margin"
    keys = {"singular_margin": None}
    doc = "|det(J_q diag(1 / eta_scale))| >= singular_margin, the sign of the start kept [-]"
    what = "|det J_q| (normalized)"

    def margin(self, problem: Problem, outputs: dict[str, np.ndarray]) -> np.ndarray:
        det_n = np.asarray(outputs["det_n"]).ravel()
        return (float(np.sign(det_n[0])) or 1.0) * det_n

    def add_rows(
        self, cons: Constraints, problem: Problem, pts: dict[str, ca.MX], E: ca.MX, Ed: ca.MX
    ) -> None:
        from pmplan.planning.points import det_sign

        lo = problem.limits.singular_margin
        expr = det_sign(problem) * pts["det_n"]
        cons.add("singular_margin", expr, lo, np.inf, "sign(det_n(start)) det_n")


class BoxLimit(Limit):
    """eta_lower <= eta <= eta_upper [SI] (n,), default: the robot file's workspace. Without
    a path the box is the state's bounds (``state_bounds``); with one, rows on
    eta = path(s) at the points."""

    name = "eta_box"
    keys = {"eta_lower": "n", "eta_upper": "n"}
    doc = "eta_lower <= eta <= eta_upper, the workspace box [SI]"

    def read(self, rd: Any, table: dict[str, Any], robot: Robot) -> dict[str, Any]:
        ws, n = robot.params.workspace, robot.mechanism.n
        lo = rd.vec("limits.eta_lower", table["eta_lower"], n) if "eta_lower" in table else ws.lower
        hi = rd.vec("limits.eta_upper", table["eta_upper"], n) if "eta_upper" in table else ws.upper
        if not np.all(lo < hi):
            rd.fail("limits.eta_upper", hi.tolist(), f"must exceed eta_lower = {lo.tolist()}")
        return {"eta_lower": lo, "eta_upper": hi}

    def check(self, c: Any, limits: Limits, mech: Mechanism) -> None:
        c.vec("limits.eta_lower", limits.eta_lower, mech.n)
        c.vec("limits.eta_upper", limits.eta_upper, mech.n)
        if not np.all(_vec(limits.eta_lower) < _vec(limits.eta_upper)):
            lo = _vec(limits.eta_lower).tolist()
            c.fail("limits.eta_upper", limits.eta_upper, f"must exceed eta_lower = {lo}")

    def add_rows(
        self, cons: Constraints, problem: Problem, pts: dict[str, ca.MX], E: ca.MX, Ed: ca.MX
    ) -> None:
        if problem.path is not None:
            lim = problem.limits
            lo, hi = lim.eta_lower[:, None], lim.eta_upper[:, None]
            cons.add("path_eta", E, lo, hi, "eta in the box")

    def state_bounds(self, problem: Problem) -> tuple[np.ndarray, np.ndarray] | None:
        lim = problem.limits
        return _chain_rows(problem, 0, _vec(lim.eta_lower), _vec(lim.eta_upper))

    def violations(self, problem: Problem, s: DenseSample) -> dict[str, float]:
        lim = problem.limits
        span = lim.eta_upper - lim.eta_lower
        return {
            "eta_lower": excess(lim.eta_lower - s.eta, span),
            "eta_upper": excess(s.eta - lim.eta_upper, span),
        }


class EtaSpeedLimit(Limit):
    """|eta_d_j| <= eta_d_max_j [SI per s] (n,): the state's bounds, or rows along a path."""

    name = "eta_d_max"
    keys = {"eta_d_max": "n"}
    doc = "|eta_j_d| <= eta_d_max_j, pose speeds [SI per s]"
    retime_key = "eta_d_max"

    def add_rows(
        self, cons: Constraints, problem: Problem, pts: dict[str, ca.MX], E: ca.MX, Ed: ca.MX
    ) -> None:
        vmax = problem.limits.eta_d_max
        if problem.path is not None and vmax is not None:
            cons.add("path_eta_d", Ed / vmax[:, None], -1.0, 1.0, "eta_d / eta_d_max")

    def state_bounds(self, problem: Problem) -> tuple[np.ndarray, np.ndarray] | None:
        vmax = problem.limits.eta_d_max
        return None if vmax is None else _chain_rows(problem, 1, -_vec(vmax), _vec(vmax))

    def violations(self, problem: Problem, s: DenseSample) -> dict[str, float]:
        vm = problem.limits.eta_d_max
        return {} if vm is None else {"eta_d_max": excess(np.abs(s.eta_d) - vm, vm)}


class JerkLimit(Limit):
    """|eta_ddd_j| <= eta_ddd_max_j [SI per s^3] (n,): the control's bounds (no path)."""

    name = "eta_ddd_max"
    keys = {"eta_ddd_max": "n"}
    doc = "|eta_j_ddd| <= eta_ddd_max_j, pose jerks [SI per s^3] (not along a [path])"

    def check_problem(self, c: Any, problem: Problem) -> None:
        if problem.path is not None and problem.limits.eta_ddd_max is not None:
            c.fail(
                "limits.eta_ddd_max",
                problem.limits.eta_ddd_max,
                "not enforced along a [path] (the "
                "control there is the path parameter's jerk): remove it",
            )

    def jerk_bound(self, problem: Problem) -> np.ndarray | None:
        jm = problem.limits.eta_ddd_max
        return None if jm is None else _vec(jm)

    def violations(self, problem: Problem, s: DenseSample) -> dict[str, float]:
        jm = problem.limits.eta_ddd_max
        if jm is None or problem.path is not None:
            return {}
        return {"eta_ddd_max": excess(np.abs(s.jerk.T) - jm, jm)}


#: The limits, in the order of the NLP's constraint blocks.
LIMITS: list[Limit] = [
    ForceLimit(),
    StrokeLimit(),
    ActuatorSpeedLimit(),
    ReachLimit(),
    SingularityLimit(),
    BoxLimit(),
    EtaSpeedLimit(),
    JerkLimit(),
]


def register_limit(limit: Limit) -> Limit:
    """Add ``limit`` to LIMITS (after the others; one of the same name is replaced);
    its keys become [limits] keys of problem files and entries of Limits.extra."""
    taken = {k for lim in LIMITS if lim.name != limit.name for k in lim.keys}
    clash = sorted(taken & set(limit.keys))
    if not limit.name or not limit.keys or clash:
        raise ValueError(f"limit {limit.name!r}: needs a name and keys not taken ({clash})")
    for i, lim in enumerate(LIMITS):
        if lim.name == limit.name:
            LIMITS[i] = limit
            return limit
    LIMITS.append(limit)
    return limit


def limit_keys() -> set[str]:
    """Every [limits] key of the registered limits."""
    return {k for lim in LIMITS for k in lim.keys}


def retime_values(limits: Limits) -> dict[str, np.ndarray | None]:
    """{RetimeLimits field: value} of the limits with a retiming form
    (``pmplan.retiming.RetimeLimits(**retime_values(limits))``)."""
    return {lim.retime_key: lim.value(limits, lim.retime_key) for lim in LIMITS if lim.retime_key}
