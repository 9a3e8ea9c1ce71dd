"""``pmplan reactions``: joint reactions and compatible deformation along a trajectory
(paper eqs. 35-44, Figs. 4 and 5).

Writes to --out (default results/reactions):

- ``reactions.csv``: t, the state columns, f1..f3 [N]; for each joint J of P1 A1 B1 P2 A2
  B2 P3 A3 B3: J_Fx, J_Fy, J_Fz [N], J_Mx, J_My, J_Mz [N m] (base axes, moment about the
  joint centre, exerted by the proximal on the distal body); deflection1, deflection2 [m]
  (of B_i along u), twist1, twist2 [rad] (about the link axis); compat_det [-];
- ``reactions.png`` (Fig. 4), ``deformation.png`` (Fig. 5; the other compatibility
  dashed, for comparison);
- ``summary.json``: peaks, the times where the chosen compatibility is singular.
"""

from __future__ import annotations

import argparse
import dataclasses
import warnings

import numpy as np

from pmplan.analysis.reactions import (
    COMPATIBILITY,
    DEFAULT_COMPATIBILITY,
    JOINT_NAMES,
    Reactions,
    solve_reactions,
)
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
from pmplan.motion.trajectory import STATE_COLUMNS, Trajectory

_AXES = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")


def register(sub: SubParsers) -> None:
    p = sub.add_parser(
        "reactions",
        help="joint reactions and compatible deformation along (49) or a CSV (Figs. 4, 5)",
    )
    add_robot_argument(p)
    p.add_argument("--trajectory", default=None, help="trajectory CSV (t, z, theta, phi, ...)")
    add_samples_argument(p, 501)
    p.add_argument(
        "--compatibility",
        choices=COMPATIBILITY,
        default=DEFAULT_COMPATIBILITY,
        help="energy: complementary energy stationary in the redundant modes (default, as "
        "in problem files and trajectory.csv of pmplan solve); paper: eqs. (42)-(43), equal "
        "deflection and twist (singular on the paper's trajectory at t = 0.4415 s)",
    )
    p.add_argument("--out", default="results/reactions", help="output directory")
    p.add_argument("--force", action="store_true", help="overwrite an existing output directory")
    p.set_defaults(func=run)


def singular_times(t: np.ndarray, det: np.ndarray) -> list[float]:
    """Times [s] where compat_det changes sign between samples (linear interpolation)."""
    k = np.flatnonzero(np.sign(det[:-1]) * np.sign(det[1:]) < 0)
    return [float(t[j] - det[j] * (t[j + 1] - t[j]) / (det[j + 1] - det[j])) for j in k]


def reactions_table(traj: Trajectory, result: Reactions) -> dict[str, np.ndarray]:
    """CSV columns of one solve_reactions result along a trajectory (module doc)."""
    cols = {k: traj.columns()[k] for k in STATE_COLUMNS}
    for i in range(3):
        cols[f"f{i + 1}"] = result.f[:, i]
    for name in JOINT_NAMES:
        for c, axis in enumerate(_AXES):
            cols[f"{name}_{axis}"] = result.wrenches[name][:, c]
    for i in range(2):
        cols[f"deflection{i + 1}"] = result.deformation.deflection[:, i]
    for i in range(2):
        cols[f"twist{i + 1}"] = result.deformation.twist[:, i]
    cols["compat_det"] = result.compat_det
    return cols


def run(args: argparse.Namespace) -> int:
    from pmplan.plotting import plot_deformation, plot_reactions, save_figure

    check_output_dir(args.out, args.force)
    robot = Robot.from_file(robot_path(args.robot))
    traj, label = trajectory_from_args(args.trajectory, args.samples, robot)
    chosen = args.compatibility
    other = next(c for c in COMPATIBILITY if c != chosen)
    res = solve_reactions(robot, traj.eta, traj.eta_d, traj.eta_dd, chosen)
    res_other = solve_reactions(robot, traj.eta, traj.eta_d, traj.eta_dd, other)
    t_sing = singular_times(traj.t, res.compat_det)
    if t_sing:
        warnings.warn(
            f"the {chosen} compatibility conditions are singular at t = "
            f"{', '.join(f'{x:.4f}' for x in t_sing)} s: the redundant reactions are unbounded "
            f"there (try --compatibility {other})",
            stacklevel=1,
        )
    peaks = {n: np.abs(w).max(axis=0) for n, w in res.wrenches.items()}
    d, d_o = res.deformation, res_other.deformation
    summary = {
        "robot": robot.params.source,
        "trajectory": label,
        "compatibility": chosen,
        "stiffness": dataclasses.asdict(robot.params.stiffness),
        "peak_abs_f_N": np.abs(res.f).max(axis=0),
        "peak_abs_wrench": {n: dict(zip(_AXES, p.tolist(), strict=True)) for n, p in peaks.items()},
        "peak_abs_deflection_m": np.abs(d.deflection).max(axis=0),
        "peak_abs_twist_rad": np.abs(d.twist).max(axis=0),
        "singular_times_s": t_sing,
        f"{other}_peak_abs_deflection_m": np.abs(d_o.deflection).max(axis=0),
        f"{other}_peak_abs_twist_rad": np.abs(d_o.twist).max(axis=0),
    }
    title = f"{robot.params.name}: {label}, {chosen} compatibility"
    with atomic_output_dir(args.out, args.force) as tmp:
        write_csv(tmp / "reactions.csv", reactions_table(traj, res))
        write_summary(tmp / "summary.json", summary, inputs=summary_inputs(robot, args.trajectory))
        save_figure(
            plot_reactions(traj.t, res.wrenches, res.f, title=title, t_marks=t_sing),
            tmp / "reactions.png",
        )
        save_figure(
            plot_deformation(traj.t, {chosen: d, other: d_o}, title=title, t_marks=t_sing),
            tmp / "deformation.png",
        )
    pd, pt = np.abs(d.deflection).max(), np.abs(d.twist).max()
    f_peaks = ", ".join(f"f{i + 1} {v:.2f}" for i, v in enumerate(summary["peak_abs_f_N"]))
    print(f"peak |f| [N]: {f_peaks}")
    print(f"peak deflection along u {1e3 * pd:.4g} mm, twist {pt:.4g} rad ({chosen})")
    print(f"wrote {args.out}/reactions.csv, reactions.png, deformation.png, summary.json")
    return 0
