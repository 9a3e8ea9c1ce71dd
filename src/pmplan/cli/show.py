"""``pmplan show --pose Z,THETA,PHI --out FILE.png``: the mechanism drawn at one pose.

The drawing (``pmplan.plotting.drawing``) shows the rails, the sliders, the links with
their U, R and S joints, the platform with its frame and parasitic offset, the
static actuator forces (those that hold the robot at rest at the pose) as arrows, and
the workspace box as the region of the platform centre. The pose is in SI units
(z [m], theta [rad], phi [rad]); write ``--pose=-0.01,...`` for a negative first value.
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np

from pmplan.cli.common import add_robot_argument, int_at_least, robot_path
from pmplan.errors import ConfigError
from pmplan.io.output import atomic_output_file
from pmplan.model.robot import Robot

#: Image formats matplotlib writes that `pmplan show` accepts.
IMAGE_SUFFIXES = (".png", ".pdf", ".svg")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("show", help="draw the mechanism at a pose (3-D, PNG)")
    add_robot_argument(p)
    p.add_argument(
        "--pose",
        required=True,
        metavar="Z,THETA,PHI",
        help="the pose eta = (z [m], theta [rad], phi [rad]), e.g. 0.05,0.1,-0.05",
    )
    p.add_argument("--out", required=True, help="image file (.png, .pdf or .svg)")
    p.add_argument("--no-forces", action="store_true", help="do not draw the static forces")
    p.add_argument(
        "--dpi", type=int_at_least(10, 2400), default=130, help="resolution of a PNG (default 130)"
    )
    p.add_argument("--force", action="store_true", help="overwrite an existing file")
    p.set_defaults(func=run)


def parse_pose(text: str, arg: str = "--pose") -> np.ndarray:
    """'Z,THETA,PHI' -> eta (3,) [m, rad, rad]; ConfigError naming the argument otherwise."""
    parts = [s.strip() for s in text.split(",")]
    try:
        eta = np.array([float(s) for s in parts])
    except ValueError:
        eta = np.array([])
    if eta.shape != (3,) or not np.all(np.isfinite(eta)):
        raise ConfigError(arg, "Z,THETA,PHI", text, "expected three finite numbers in m, rad, rad")
    return eta


def run(args: argparse.Namespace) -> int:
    from pmplan.model.geometry import mechanism_geometry
    from pmplan.plotting import plot_mechanism, save_figure

    eta = parse_pose(args.pose)
    out = args.out
    if not str(out).lower().endswith(IMAGE_SUFFIXES):
        raise ConfigError("--out", "suffix", out, f"expected one of {', '.join(IMAGE_SUFFIXES)}")
    robot = Robot.from_file(robot_path(args.robot))
    robot.check_poses(eta)
    ws = robot.params.workspace
    if np.any(eta < ws.lower) or np.any(eta > ws.upper):
        warnings.warn(
            f"pose {args.pose} lies outside the robot's workspace box "
            f"(z {ws.z}, theta {ws.theta}, phi {ws.phi})",
            stacklevel=1,
        )
    f = None if args.no_forces else robot.static_forces(eta)
    geom = mechanism_geometry(robot, eta, f=f)
    title = f"{robot.params.name}" + ("" if f is None else ": static actuator forces")
    with atomic_output_file(out, args.force) as tmp:
        save_figure(plot_mechanism(geom, title=title), tmp, dpi=args.dpi)
    q = 1e3 * geom.q
    x, y = geom.parasitic_xy
    print(
        f"q = {q[0]:.2f} / {q[1]:.2f} / {q[2]:.2f} mm, parasitic x = {1e3 * x:.3f} mm, "
        f"y = {1e3 * y:.3f} mm"
        + ("" if f is None else f", static f = {f[0]:.2f} / {f[1]:.2f} / {f[2]:.2f} N")
    )
    print(f"wrote {out}")
    return 0
