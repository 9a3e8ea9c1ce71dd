"""Writing results: a directory (or one file) is filled under a temporary name, then moved
into place.

A failure while writing leaves nothing half-written, and an existing result is
not overwritten unless ``force`` is given.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from pmplan.errors import PmplanError


class OutputExistsError(PmplanError, FileExistsError):
    """The output directory exists and --force was not given."""


@contextmanager
def atomic_output_dir(out: str | Path, force: bool = False) -> Iterator[Path]:
    """Yield a temporary directory beside ``out``; on success it becomes ``out``."""
    out = Path(out)
    if out.exists() and not force:
        raise OutputExistsError(f"{out}: exists; pass --force to overwrite it")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
        old.rmdir()
        out.rename(old)
        tmp.rename(out)
        shutil.rmtree(old, ignore_errors=True)
    else:
        tmp.rename(out)


@contextmanager
def atomic_output_file(out: str | Path, force: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside ``out`` (same suffix, so writers that go by the
    extension pick the format); on success it replaces ``out``, on failure it is removed.
    An existing ``out`` raises OutputExistsError unless ``force``."""
    out = Path(out)
    if out.exists() and not force:
        raise OutputExistsError(f"{out}: exists; pass --force to overwrite it")
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{out.stem}.tmp-", suffix=out.suffix, dir=out.parent)
    os.close(fd)
    tmp = Path(name)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 would outlive the rename
    try:
        yield tmp
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, out)


def write_json(path: str | Path, data: dict) -> None:
    """Write a dict as indented JSON (numpy scalars and arrays converted)."""

    def default(o):
        if hasattr(o, "tolist"):
            return o.tolist()
        raise TypeError(f"not JSON serializable: {type(o).__name__}")

    Path(path).write_text(json.dumps(data, indent=2, default=default) + "\n")
