"""The project's own exceptions: every error a user can cause names what caused it."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any


class PmplanError(Exception):
    """Base class of every error pmplan raises on purpose."""


class ConfigError(PmplanError, ValueError):
    """A robot or problem file is malformed: names the file, the key and the value."""

    def __init__(self, path: object, key: str, value: object, reason: str):
        self.path = str(path)
        self.key = key
        self.value = value
        self.reason = reason
        super().__init__(f"{self.path}: key '{key}' = {value!r}: {reason}")


class PoseError(PmplanError, ValueError):
    """A pose is unreachable or singular: names the pose (z [m], theta [rad], phi [rad])."""

    def __init__(self, eta: object, reason: str):
        self.eta = eta
        self.reason = reason
        super().__init__(f"pose eta = (z, theta, phi) = {_fmt_eta(eta)}: {reason}")


class UnreachablePoseError(PoseError):
    """A pose outside the reachable set (a root argument of the inverse kinematics < 0)."""


class SingularPoseError(PoseError):
    """A pose where dq/deta is singular (the actuators cannot control the platform)."""


class OutputError(PmplanError, OSError):
    """An output cannot be written where asked (bad name, unwritable or occupied place)."""


class NonFiniteError(PmplanError, ArithmeticError):
    """A result holds nan or an infinity: nothing is written."""


class SolveError(PmplanError, RuntimeError):
    """An optimal-control or retiming solve failed, or its verification did not pass.

    result: the failed solve's typed result (pmplan.planning.planner.Result), if any."""

    result: Any = None


class VerificationError(SolveError):
    """A solution re-evaluated on the dense grid violates a limit or its tolerance."""


def _fmt_eta(eta: object) -> str:
    """eta as "(z m, theta rad, phi rad)", or its repr when it is not three numbers."""
    if not isinstance(eta, Iterable):
        return repr(eta)
    try:
        z, th, ph = (float(v) for v in eta)
    except (TypeError, ValueError):
        return repr(eta)
    return f"({z:.6g} m, {th:.6g} rad, {ph:.6g} rad)"
