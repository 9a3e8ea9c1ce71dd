"""A solved motion that evaluates at any time, saved and loaded (``pmplan.load_result``).

    loaded = load_result(result_dir)                   # a Result, as pmplan.solve gives
    tr = loaded.evaluate(t)   # Trajectory: eta, eta_d, eta_dd, parasitic, q, q_d, q_dd, f

The Result type, its collocation polynomials and the loading are
``pmplan.planning.result``'s (one type for solved and loaded results); the files of a
result directory are ``pmplan.io.results``'s. This module keeps the names the control
code and older scripts import: ``LoadedResult`` is ``Result``.
"""

from __future__ import annotations

from pathlib import Path

from pmplan.io.provenance import file_sha256
from pmplan.io.results import ROBOT_FILE, SOLUTION_FILE
from pmplan.planning.problem import Problem
from pmplan.planning.result import (
    CollocationPolynomial,
    Result,
    actuator_accelerations,
    evaluate,
    load_result,
)

__all__ = [
    "ROBOT_FILE",
    "SOLUTION_FILE",
    "CollocationPolynomial",
    "LoadedResult",
    "actuator_accelerations",
    "evaluate",
    "load_result",
    "write_solution",
]

#: A result loaded back from its directory: the one Result type (``pmplan.planning.result``).
LoadedResult = Result


def write_solution(
    out: Path, result: Result, problem: Problem, robot_written: bool = False
) -> None:
    """solution.npz (the polynomials) and robot.toml (a copy of the robot file; with
    robot_written, the one already in ``out``: co-design's optimal robot) into the result
    directory ``out`` (``pmplan.planning.result.write_result_files`` writes them all)."""
    import shutil

    if not robot_written:
        shutil.copyfile(problem.robot.params.source, Path(out) / ROBOT_FILE)
    result.polynomial.save(
        Path(out) / SOLUTION_FILE,
        name=problem.name,
        compatibility=problem.compatibility,
        robot_sha256=file_sha256(Path(out) / ROBOT_FILE) or "",
    )
