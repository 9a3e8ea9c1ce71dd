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
from .ocp import Problem
from .planner import Result, Verification, solve
from .problem_file import load_problem
from .robot import BODY_NAMES, POINT_NAMES, KinematicMaps, Pose, Robot

__all__ = [
    "BODY_NAMES",
    "POINT_NAMES",
    "ConfigError",
    "KinematicMaps",
    "PmplanError",
    "Pose",
    "PoseError",
    "Problem",
    "Result",
    "Robot",
    "SingularPoseError",
    "SolveError",
    "UnreachablePoseError",
    "Verification",
    "VerificationError",
    "load_problem",
    "solve",
]
