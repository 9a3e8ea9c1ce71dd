"""Small solved result directories shared by the control tests, and the shipped problems
with another solver (not a test module)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from pmplan.cli.app import main
from pmplan.planning.problem import Problem
from pmplan.planning.problem_file import load_problem

ROOT = Path(__file__).resolve().parents[1]


def shipped_with_solver(name: str, solver: str, intervals: int, **options: float | str) -> Problem:
    """problems/NAME.toml at ``intervals`` without continuation, solved by ``solver`` with
    ``options`` (added to the file's options for IPOPT, alone for another solver)."""
    problem = load_problem(ROOT / "problems" / f"{name}.toml")
    opts = {**problem.transcription.ipopt, **options} if solver == "ipopt" else dict(options)
    tr = dataclasses.replace(problem.transcription, intervals=intervals, continuation=(),
                             solver=solver, ipopt=opts)  # fmt: skip
    return dataclasses.replace(problem, transcription=tr)


#: The paper's poses in 0.5 s, minimum integral of f^T f, on a coarse grid (seconds to solve).
MIN_FORCE = """robot = "paper"
name = "small_min_force"
[horizon]
duration = 0.5
[start]
eta = [0.020, -0.17453292519943295, -0.17453292519943295]
[end]
eta = [0.080, 0.17453292519943295, 0.17453292519943295]
[objective]
force_l2 = 1.0
[limits]
eta_ddd_max = [115.0, 670.0, 670.0]
[transcription]
intervals = 10
degree = 3
"""
#: Minimum time along the straight line of (49), |f_i| <= 300 N (free duration, a path).
PATH_TIME = """robot = "paper"
name = "small_path_time"
[path]
waypoints = [
    [0.020, -0.17453292519943295, -0.17453292519943295],
    [0.080, 0.17453292519943295, 0.17453292519943295],
]
[horizon]
duration = "free"
lower = 0.01
upper = 2.0
guess = 0.3
[objective]
time = 1.0
[limits]
f_max = 300.0
[transcription]
intervals = 10
degree = 3
scheme = "legendre"
"""


def solve_to(directory: Path, text: str) -> Path:
    """Write a problem file and ``pmplan solve`` it into directory/result; the result dir."""
    problem = directory / "problem.toml"
    problem.write_text(text)
    out = directory / "result"
    status = main(["solve", str(problem), "--out", str(out), "--quiet"])
    assert status == 0, f"pmplan solve {problem} failed with status {status}"
    return out
