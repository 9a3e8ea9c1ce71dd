"""What the subcommands share: the --robot argument and the trajectory a command reads."""

from __future__ import annotations

from pathlib import Path

from pmplan.model.presets import PRESETS, robot_file

#: The robot preset used when --robot is not given.
DEFAULT_ROBOT = "paper"


def add_robot_argument(parser) -> None:
    """--robot FILE (default: the paper preset)."""
    parser.add_argument(
        "--robot",
        default=None,
        help=f"robot preset ({', '.join(PRESETS)}) or robot file (TOML); default {DEFAULT_ROBOT}",
    )


def robot_path(arg: str | None) -> Path:
    """The robot file named on the command line (a preset name or a path), or the paper
    preset."""
    return robot_file(arg if arg else DEFAULT_ROBOT)


def trajectory_from_args(path: str | None, samples: int):
    """(Trajectory, label): the CSV named by --trajectory, or the paper's (49) sampled
    ``samples`` times over its 0.5 s."""
    from pmplan.io.csvfile import read_trajectory
    from pmplan.motion.trajectory import paper_trajectory

    if path:
        return read_trajectory(path), Path(path).name
    return paper_trajectory(samples), "paper trajectory (49)"
