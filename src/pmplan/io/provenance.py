"""What a result needs to be reproduced, recorded in every summary.json.

``write_summary(path, summary, inputs=..., solver=...)`` adds a "provenance" table to a
command's summary and writes it (strict JSON): the pmplan version and git commit (when
pmplan runs from a git checkout), the Python, NumPy, CasADi, IPOPT and fatrop versions
(the solvers' from the shared libraries CasADi ships), the effective solver options,
and the sha256 of every input file's content.
"""

from __future__ import annotations

import functools
import hashlib
import platform
import re
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Any

from pmplan.io.output import write_json

__all__ = ["file_sha256", "provenance", "software_versions", "write_summary"]


def file_sha256(path: str | Path) -> str | None:
    """The sha256 (hex) of a file's content, or None if it cannot be read."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def _package_version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


@functools.lru_cache(maxsize=1)
def _git_commit() -> str | None:
    """The commit of the checkout pmplan's source lies in ("+dirty" if modified), or None."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no", "."],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+dirty" if dirty else "") if re.fullmatch(r"[0-9a-f]{40}", head) else None


def _shared_library_version(directory: Path, stem: str) -> str | None:
    """The version in the newest name lib<stem>.so.X.Y.Z in ``directory``, or None."""
    found = []
    for p in directory.glob(f"lib{stem}.so.*"):
        m = re.fullmatch(rf"lib{stem}\.so\.(\d+(?:\.\d+)*)", p.name)
        if m:
            found.append(tuple(int(x) for x in m.group(1).split(".")))
    return ".".join(map(str, max(found))) if found else None


@functools.lru_cache(maxsize=1)
def software_versions() -> dict[str, str | None]:
    """Versions of pmplan (and its git commit), Python, NumPy, CasADi, IPOPT, fatrop."""
    import casadi as ca
    import numpy as np

    ca_dir = Path(ca.__file__).resolve().parent
    return {
        "pmplan": _package_version("pmplan"),
        "pmplan_git_commit": _git_commit(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "casadi": str(getattr(ca, "__version__", None)),
        "ipopt": _shared_library_version(ca_dir, "ipopt"),
        "fatrop": _shared_library_version(ca_dir, "fatrop"),
    }


def provenance(
    inputs: dict[str, str | Path | None] | None = None,
    solver: dict[str, Any] | None = None,
    extra_versions: tuple[str, ...] = (),
) -> dict[str, Any]:
    """The provenance table: versions, solver options, input files and their sha256.

    inputs: role -> file (e.g. {"problem": ..., "robot": ...}; None entries are skipped);
    solver: {"name": ..., "options": {...}} as passed to the solver; extra_versions:
    further distributions whose versions matter ("toppra", "exudyn").
    """
    versions: dict[str, str | None] = dict(software_versions())
    for name in extra_versions:
        versions[name] = _package_version(name)
    files = {
        role: {"path": str(p), "sha256": file_sha256(p)}
        for role, p in (inputs or {}).items()
        if p is not None
    }
    return {"versions": versions, "solver": solver, "input_files": files}


def write_summary(
    path: str | Path,
    summary: dict[str, Any],
    inputs: dict[str, str | Path | None] | None = None,
    solver: dict[str, Any] | None = None,
    extra_versions: tuple[str, ...] = (),
) -> None:
    """Write ``summary`` with its "provenance" table (see ``provenance``) as strict JSON."""
    write_json(path, {**summary, "provenance": provenance(inputs, solver, extra_versions)})
