"""Motions in eta = (z, theta, phi), robot-free: sampled trajectories and geometric paths."""

from pmplan.motion.path import GeometricPath
from pmplan.motion.trajectory import (
    PAPER_DURATION,
    PAPER_END,
    PAPER_START,
    Trajectory,
    paper_trajectory,
    quintic,
)

__all__ = [
    "PAPER_DURATION",
    "PAPER_END",
    "PAPER_START",
    "GeometricPath",
    "Trajectory",
    "paper_trajectory",
    "quintic",
]
