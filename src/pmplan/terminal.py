"""Progress bars for long computations (DME maps, cross-checks, retiming): tqdm on a
terminal, nothing when stderr is not a TTY (a pipe, a file, a test, a notebook's
captured stream) or when the environment sets TQDM_DISABLE=1.

The bottom layer beside ``pmplan.errors``: any package may use it; it knows no model.
"""

from __future__ import annotations

from typing import Any

from tqdm import tqdm

__all__ = ["progress_bar"]


def progress_bar(total: float, desc: str, unit: str = "it", **kw: Any) -> tqdm:
    """A tqdm bar on stderr over ``total`` units, shown only on a terminal.

    Use as a context manager and ``bar.update(n)``; ``bar.disable`` is True when
    nothing is shown (callers can then skip the work of updating it). The bar is
    removed when done (leave=False), so the command's own summary lines stay clean.
    """
    return tqdm(total=total, desc=desc, unit=unit, disable=None, leave=False, **kw)
