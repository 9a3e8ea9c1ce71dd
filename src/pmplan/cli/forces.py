"""``pmplan forces``: actuator forces and coordinates along a trajectory (paper Fig. 3)."""

from __future__ import annotations

import argparse

import numpy as np

from pmplan.cli.common import (
    SubParsers,
    add_robot_argument,
    add_samples_argument,
    robot_path,
    summary_inputs,
    trajectory_from_args,
)
from pmplan.io.csvfile import write_csv
from pmplan.io.output import atomic_output_dir, check_output_dir
from pmplan.io.provenance import write_summary
from pmplan.model.robot import Robot
from pmplan.motion.trajectory import STATE_COLUMNS, Trajectory, motion_columns


def register(sub: SubParsers) -> None:
    p = sub.add_parser("forces", help="actuator forces along the paper's trajectory (49) or a CSV")
    add_robot_argument(p)
    p.add_argument("--trajectory", default=None, help="trajectory CSV (t, z, theta, phi, ...)")
    add_samples_argument(p, 501)
    p.add_argument("--out", default="results/forces", help="output directory")
    p.add_argument("--force", action="store_true", help="overwrite an existing output directory")
    p.set_defaults(func=run)


def forces_table(robot: Robot, traj: Trajectory) -> dict[str, np.ndarray]:
    """Columns t, state, x, y, q1..3 [m], q1_d..3_d [m/s], f1..3 [N] of a trajectory."""
    f = robot.actuation_forces(traj.eta, traj.eta_d, traj.eta_dd)
    out = robot.fn.ik(traj.eta.T)
    q = np.asarray(out[0]).T
    P = np.asarray(out[1]).T
    q_d = robot.actuator_velocities(traj.eta, traj.eta_d)
    state = traj.columns()
    return {**{k: state[k] for k in STATE_COLUMNS}, **motion_columns(P, q, q_d, f)}


def run(args: argparse.Namespace) -> int:
    from pmplan.plotting import plot_forces, save_figure

    check_output_dir(args.out, args.force)
    robot = Robot.from_file(robot_path(args.robot))
    traj, label = trajectory_from_args(args.trajectory, args.samples, robot)
    cols = forces_table(robot, traj)
    f = np.column_stack([cols[f"f{i}"] for i in (1, 2, 3)])
    q = np.column_stack([cols[f"q{i}"] for i in (1, 2, 3)])
    peaks = np.abs(f).max(axis=0)
    with atomic_output_dir(args.out, args.force) as tmp:
        write_csv(tmp / "forces.csv", cols)
        write_summary(
            tmp / "summary.json",
            {"robot": robot.params.source, "trajectory": label, "peak_abs_force_N": peaks},
            inputs=summary_inputs(robot, args.trajectory),
        )
        fig = plot_forces(traj.t, f, q, title=f"{robot.params.name}: {label}")
        save_figure(fig, tmp / "forces.png")
    print(f"peak |f| [N]: f1 {peaks[0]:.2f}, f2 {peaks[1]:.2f}, f3 {peaks[2]:.2f}")
    print(f"wrote {args.out}/forces.csv, forces.png, summary.json")
    return 0
