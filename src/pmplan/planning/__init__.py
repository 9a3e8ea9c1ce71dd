"""The planner: the optimal control Problem, problem files, the direct-collocation
transcription (the only code that touches IPOPT), solve and dense verification."""

from pmplan.planning.chain import chain_to_eta
from pmplan.planning.planner import Result, StartRelaxation, Verification, solve
from pmplan.planning.problem import (
    OBJECTIVE_TERMS,
    BoundaryState,
    Horizon,
    Limits,
    Problem,
    TranscriptionOptions,
    VerifyOptions,
)
from pmplan.planning.problem_file import load_problem
from pmplan.planning.replan import Replanner

__all__ = [
    "OBJECTIVE_TERMS",
    "BoundaryState",
    "Horizon",
    "Limits",
    "Problem",
    "Replanner",
    "Result",
    "StartRelaxation",
    "TranscriptionOptions",
    "Verification",
    "chain_to_eta",
    "VerifyOptions",
    "load_problem",
    "solve",
]
