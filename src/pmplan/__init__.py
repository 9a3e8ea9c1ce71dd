"""pmplan: model, optimal control and retiming of the 2PUR-PSR parallel manipulator."""

from .errors import (
    ConfigError,
    PmplanError,
    PoseError,
    SingularPoseError,
    SolveError,
    UnreachablePoseError,
    VerificationError,
)
from .robot import BODY_NAMES, POINT_NAMES, KinematicMaps, Pose, Robot

__all__ = [
    "BODY_NAMES",
    "POINT_NAMES",
    "ConfigError",
    "KinematicMaps",
    "PmplanError",
    "Pose",
    "PoseError",
    "Robot",
    "SingularPoseError",
    "SolveError",
    "UnreachablePoseError",
    "VerificationError",
]
