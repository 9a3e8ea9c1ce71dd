"""The lazy import of exudyn and its console: the only place pmplan imports exudyn.

Every module of ``pmplan.crosscheck`` that needs the engine calls ``load_exudyn()``
inside a function, so that ``import pmplan.crosscheck`` works without exudyn.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from types import ModuleType
from typing import Any

from pmplan.errors import PmplanError

__all__ = ["CrosscheckError", "ItemIndex", "exudyn_available", "load_exudyn", "quiet_stdout"]

#: An item number of an Exudyn MainSystem (exudyn.NodeIndex, ObjectIndex, MarkerIndex,
#: LoadIndex or SensorIndex; compared by identity, int() gives the number). Typed Any
#: so that exudyn stays an import made on first use.
ItemIndex = Any


class CrosscheckError(PmplanError, RuntimeError):
    """The multibody engine failed (solver did not converge) or is not installed."""


def exudyn_available() -> bool:
    """True if the exudyn package can be imported."""
    try:
        import exudyn  # noqa: F401
    except ImportError:
        return False
    return True


def load_exudyn() -> tuple[ModuleType, ModuleType, ModuleType]:
    """(exudyn, exudyn.itemInterface, exudyn.rigidBodyUtilities), imported on first use.

    Raises CrosscheckError (naming the package to install) if exudyn is missing.
    """
    try:
        import exudyn
        import exudyn.itemInterface as items
        import exudyn.rigidBodyUtilities as rbu
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise CrosscheckError(
            "the cross-check needs the 'exudyn' package (pip install exudyn)"
        ) from exc
    return exudyn, items, rbu


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Silence output written by Exudyn's C++ core to fd 1 (e.g. its inertia warnings)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
            yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, fd)
        os.close(saved)
