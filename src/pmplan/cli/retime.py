"""``pmplan retime``: the time-optimal motion along a problem's path (TOPP-RA)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pmplan.errors import ConfigError
from pmplan.io.csvfile import write_csv
from pmplan.io.output import atomic_output_dir, write_json
from pmplan.planning.problem_file import load_problem

if TYPE_CHECKING:
    from pmplan.retiming import RetimeResult

#: Columns of trajectory.csv: those of ``pmplan solve``.
TRAJECTORY_COLUMNS = (
    "t", "z", "theta", "phi", "z_d", "theta_d", "phi_d", "z_dd", "theta_dd", "phi_dd",
    "x", "y", "q1", "q2", "q3", "q1_d", "q2_d", "q3_d", "f1", "f2", "f3",
)  # fmt: skip


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``retime`` subcommand to the subparsers sub."""
    p = sub.add_parser(
        "retime", help="time-optimal motion along a problem's [path] under its [limits] (TOPP-RA)"
    )
    p.add_argument("problem", help="problem file (TOML) with [path] and [limits] sections")
    p.add_argument("--out", default=None, help="output directory (default results/retime/NAME)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output directory")
    p.add_argument(
        "--gridpoints", type=int, default=None, help="override path.gridpoints (TOPP-RA stages + 1)"
    )
    p.add_argument(
        "--samples",
        type=int,
        default=None,
        help="dense time samples (default 4 per stage, >= 1001)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``pmplan retime``: trajectory.csv, retiming.csv, active.txt, summary.json,
    retime.png in the output directory; 0 on success."""
    from pmplan.plotting import save_figure
    from pmplan.retiming import retime

    from ..plotting.retime import plot_retime

    problem = load_problem(args.problem)
    if problem.path is None:
        raise ConfigError(args.problem, "path", None, "pmplan retime needs a [path] section")
    gridpoints = args.gridpoints or problem.gridpoints
    if gridpoints < 2:
        raise ConfigError(args.problem, "--gridpoints", gridpoints, "need at least 2")
    result = retime(problem.robot, problem.path, problem.limits, gridpoints, samples=args.samples)
    out = Path(args.out) if args.out else Path("results") / "retime" / problem.name
    cols = result.trajectory.columns()
    retiming: dict[str, np.ndarray] = {
        "t": cols["t"],
        "s": cols["s"],
        "s_d": cols["s_d"],
        "s_dd": cols["s_dd"],
    }
    for j, name in enumerate(result.limit_names):
        retiming[f"usage_{name}"] = result.usage[:, j]
    summary = result.summary()
    summary.update(
        {"problem": str(args.problem), "robot": problem.robot.params.source, "name": problem.name}
    )
    with atomic_output_dir(out, args.force) as tmp:
        write_csv(tmp / "trajectory.csv", {k: cols[k] for k in TRAJECTORY_COLUMNS})
        write_csv(tmp / "retiming.csv", retiming)
        (tmp / "active.txt").write_text(_active_table(result))
        write_json(tmp / "summary.json", summary)
        save_figure(plot_retime(result, title=f"{problem.name}"), tmp / "retime.png")
    peaks = np.abs(np.column_stack([cols[f"f{i}"] for i in (1, 2, 3)])).max(axis=0)
    print(
        f"duration {result.duration * 1e3:.3f} ms ({result.gridpoints.size} gridpoints, "
        f"toppra {result.status}); max usage {result.max_usage:.5f} of a limit"
    )
    print(f"peak |f| [N]: f1 {peaks[0]:.2f}, f2 {peaks[1]:.2f}, f3 {peaks[2]:.2f}")
    print(f"wrote {out}/trajectory.csv, retiming.csv, active.txt, summary.json, retime.png")
    return 0


def _active_table(result: RetimeResult) -> str:
    """Text table: the spans of time [s] over which each limit is the active one."""
    t = result.trajectory.t
    act = result.active
    lines = ["# t_from [s]  t_to [s]  active limit ('-': none within the tolerance)"]
    k0 = 0
    for k in range(1, t.size + 1):
        if k == t.size or act[k] != act[k0]:
            lines.append(f"{t[k0]:.6f}  {t[min(k, t.size - 1)]:.6f}  {act[k0] or '-'}")
            k0 = k
    return "\n".join(lines) + "\n"
