"""Subcommands of the ``pmplan`` command line, one module each (see pmplan.cli)."""

from __future__ import annotations

from pathlib import Path

#: The robot file used when --robot is not given.
DEFAULT_ROBOT = Path(__file__).resolve().parents[3] / "problems" / "robots" / "paper.toml"


def add_robot_argument(parser) -> None:
    """--robot FILE (default: the paper preset)."""
    parser.add_argument(
        "--robot", default=None, help="robot file (TOML); default problems/robots/paper.toml"
    )


def robot_path(arg: str | None) -> Path:
    """The robot file named on the command line, or the paper preset."""
    return Path(arg) if arg else DEFAULT_ROBOT


def trajectory_from_args(path: str | None, samples: int):
    """(Trajectory, label): the CSV named by --trajectory, or the paper's (49) sampled
    ``samples`` times over its 0.5 s."""
    from ..trajectory import paper_trajectory, read_trajectory

    if path:
        return read_trajectory(path), Path(path).name
    return paper_trajectory(samples), "paper trajectory (49)"
