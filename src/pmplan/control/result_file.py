"""The checks of a saved result, now in ``pmplan.io.results`` (kept for old imports)."""

from pmplan.io.results import (
    MATCH_TOL_REL,
    check_robot_file,
    check_same_columns,
    provenance_robot_sha256,
    read_solution,
    read_summary,
)

__all__ = [
    "MATCH_TOL_REL",
    "check_robot_file",
    "check_same_columns",
    "provenance_robot_sha256",
    "read_solution",
    "read_summary",
]
