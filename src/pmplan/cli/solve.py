"""``pmplan solve PROBLEM.toml [--out DIR]``: plan, verify, write the results and plots."""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

from pmplan.cli.common import SubParsers, int_at_least
from pmplan.io.output import atomic_output_dir, check_output_dir
from pmplan.io.results import ROBOT_FILE
from pmplan.planning.problem import Problem
from pmplan.planning.problem_file import load_problem

if TYPE_CHECKING:
    from pmplan.planning.planner import Result

#: Iterations between two progress lines by default.
PROGRESS_EVERY = 10


def register(sub: SubParsers) -> None:
    p = sub.add_parser("solve", help="solve a trajectory-optimization problem file")
    p.add_argument("problem", help="problem file (TOML), see problems/README.md")
    p.add_argument("--out", default=None, help="output directory (default results/<problem name>)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output directory")
    talk = p.add_mutually_exclusive_group()
    talk.add_argument(
        "--verbose",
        action="store_true",
        help="show the solver's own log instead of the progress lines",
    )
    talk.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.add_argument(
        "--every",
        type=int_at_least(1),
        default=PROGRESS_EVERY,
        help=f"iterations between progress lines (default {PROGRESS_EVERY})",
    )
    p.add_argument(
        "--warm-start",
        default=None,
        metavar="DIR",
        help="start from a previous result directory (or trajectory CSV) instead of the quintic",
    )
    p.set_defaults(func=run)


def write_result(
    result: Result, problem: Problem, out: Path, force: bool, verbose: bool = False
) -> None:
    """A result directory into ``out`` (atomically): the files of
    ``pmplan.planning.result.write_result_files`` (trajectory.csv, summary.json with the
    provenance, solution.npz, robot.toml: with [design], the optimal robot, written here
    by ``pmplan.design``) and the plot solution.png."""
    from pmplan.planning.result import write_result_files
    from pmplan.plotting import plot_solution, save_figure

    with atomic_output_dir(out, force) as tmp:
        if result.design:  # co-design: robot.toml is the optimal robot, ready for pmplan solve
            _write_design_robot(tmp / ROBOT_FILE, result, problem)
        write_result_files(tmp, result, problem, verbose, robot_written=bool(result.design))
        units = tuple(c.unit for c in problem.robot.mechanism.eta)
        fig = plot_solution(result.trajectory, problem.limits, title=problem.name, units=units)
        save_figure(fig, tmp / "solution.png")


def _write_design_robot(path: Path, result: Result, problem: Problem) -> None:
    """The base robot file with the optimal design parameters, as a robot file at path."""
    from pmplan.design.robot_file import robot_data_with, write_robot_file

    base = problem.robot.params
    data = robot_data_with(base.source, result.design, f"{base.name}_{problem.name}")
    values = ", ".join(f"{k} = {v!r}" for k, v in result.design.items())
    data["meta"]["description"] = (
        f"optimal design of {problem.source} (duration {result.duration:.6g} s): {values}"
    )
    write_robot_file(path, data, f"Co-design optimum of {problem.name}: {values}")


def run(args: argparse.Namespace) -> int:
    """Solve, write, report; with --quiet, warnings are silenced too (nothing but errors)."""
    with warnings.catch_warnings():
        if args.quiet:
            warnings.simplefilter("ignore")
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    from pmplan.planning.planner import solve
    from pmplan.planning.progress import ProgressPrinter

    problem = load_problem(args.problem)
    out = check_output_dir(args.out if args.out else Path("results") / problem.name, args.force)
    progress = None if (args.quiet or args.verbose) else ProgressPrinter(every=args.every)
    result = solve(problem, verbose=args.verbose, progress=progress, initial_guess=args.warm_start)
    write_result(result, problem, out, args.force, verbose=args.verbose)
    if args.quiet:
        return 0
    v = result.verification
    pk = result.peak_forces
    by = _solver_text(result, problem)
    print(
        f"{problem.name}: {result.status} in {result.iterations} iterations{by} "
        f"(build {result.build_time:.2f} s, solve {result.solve_time:.2f} s)\n"
        f"  duration {result.duration:.4f} s, "
        f"peak |f| = {' / '.join(f'{v:.2f}' for v in pk)} N, "
        f"integral f^T f dt = {result.force_l2:.1f} N^2 s\n"
        f"  verified on {len(result.trajectory.t)} points: largest limit violation "
        f"{v.max_limit_violation:.2e} ({v.worst_limit}), "
        f"force difference {v.force_difference:.3g} N"
    )
    if result.design:
        values = ", ".join(f"{k} = {x:.6g}" for k, x in result.design.items())
        print(f"  optimal design (SI): {values}; robot.toml is that robot")
    print(f"wrote {out}/trajectory.csv, summary.json, solution.png, solution.npz")
    return 0


def _solver_text(result: Result, problem: Problem) -> str:
    """' by condensed SQP (daqp)': the backend that ran (auto's choice, with its
    fallback; else the problem's solver)."""
    from pmplan.planning.backends import ran_by

    stats = result.raw.stats if result.raw is not None else {}
    title, after = ran_by(stats, problem.transcription.solver)
    return f" by {title}{after}"
