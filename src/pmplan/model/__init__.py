"""The model (paper §2-3, MODEL.md): robot files, kinematics, NOC dynamics, the Robot.

Knows nothing of planning, retiming or files other than robot files.
"""

from pmplan.model.functions import RobotFunctions
from pmplan.model.kinematics import BODY_NAMES, POINT_NAMES
from pmplan.model.params import PhysicalConsistencyWarning, RobotParams, load_robot_params
from pmplan.model.presets import PRESETS, preset_path, robot_file
from pmplan.model.robot import KinematicMaps, Pose, Robot

__all__ = [
    "BODY_NAMES",
    "POINT_NAMES",
    "PRESETS",
    "KinematicMaps",
    "PhysicalConsistencyWarning",
    "Pose",
    "Robot",
    "RobotFunctions",
    "RobotParams",
    "load_robot_params",
    "preset_path",
    "robot_file",
]
