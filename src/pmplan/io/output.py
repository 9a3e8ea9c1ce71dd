"""Writing results: a directory (or one file) is filled under a temporary name, then
moved into place.

A failure while writing leaves nothing half-written. An existing result is never
replaced unless ``force`` is given, and then only if it is a pmplan result (a
directory holding summary.json) or an empty directory: a file, or a directory of
other things (``results/`` itself, a home directory) is never replaced. The final
move happens under an exclusive lock on the parent directory, so concurrent runs
writing the same place never silently replace each other: without ``force`` all but
the first fail with OutputExistsError. The result has ordinary permissions (those of
the umask), not the 0700 of a temporary directory.
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from pmplan.errors import NonFiniteError, OutputError

__all__ = [
    "OutputExistsError",
    "atomic_output_dir",
    "atomic_output_file",
    "check_output_dir",
    "json_text",
    "write_json",
]

#: The file whose presence marks a directory as a pmplan result that --force may replace.
RESULT_MARKER = "summary.json"


class OutputExistsError(OutputError, FileExistsError):
    """The output directory exists and --force was not given (or it is not a result)."""


def check_output_dir(out: str | Path, force: bool = False) -> Path:
    """The output directory ``out``, if a result can be written there (OutputError if not).

    Checked before any work is done: the last component is a name (not "", ".", ".."),
    ``out`` does not exist (or, with ``force``, is a replaceable result, module docstring).
    """
    text = str(out)
    if not text or "\0" in text:
        raise OutputError(f"--out {text!r}: not a directory name")
    path = Path(out)
    if path.name in ("", ".", "..") or text.rstrip("/").endswith(("/.", "/..")):
        raise OutputError(f"--out {text!r}: name a new directory, not '.' or '..'")
    if len(path.name.encode("utf-8", "surrogateescape")) > 255:
        raise OutputError(f"--out {text[:40]!r}...: the name is too long for a file name")
    try:
        exists = path.exists() or path.is_symlink()
    except OSError as exc:
        raise OutputError(f"--out {text!r}: {exc.strerror or exc}") from None
    if exists:
        if not force:
            raise OutputExistsError(f"--out {text}: exists; pass --force to overwrite it")
        _check_replaceable(path)
    return path


def _check_replaceable(path: Path) -> None:
    if path.is_symlink() or not path.is_dir():
        raise OutputExistsError(
            f"--out {path}: exists and is not a directory; refusing to replace it"
        )
    try:
        entries = os.listdir(path)
    except OSError as exc:
        raise OutputError(f"--out {path}: {exc.strerror or exc}") from None
    if entries and RESULT_MARKER not in entries:
        raise OutputExistsError(
            f"--out {path}: exists and is not a pmplan result (no {RESULT_MARKER}); "
            "refusing to replace it even with --force"
        )


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _make_parent(out: Path) -> None:
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(
            f"--out {out}: cannot create its parent {out.parent}: {exc.strerror or exc}"
        ) from None


@contextmanager
def _locked(directory: Path) -> Iterator[None]:
    """An exclusive flock on ``directory`` (serializes the final moves of pmplan runs)."""
    fd = os.open(directory, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


@contextmanager
def atomic_output_dir(out: str | Path, force: bool = False) -> Iterator[Path]:
    """Yield a temporary directory beside ``out``; on success it becomes ``out``.

    OutputError (exit status 2) if ``out`` cannot be written (module docstring).
    """
    out = check_output_dir(out, force)
    _make_parent(out)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name[:200]}.tmp-", dir=out.parent))
    except OSError as exc:
        raise OutputError(f"--out {out}: cannot write in {out.parent}: {exc.strerror}") from None
    try:
        yield tmp
        tmp.chmod(0o777 & ~_umask())
        with _locked(out.parent):
            _commit(tmp, out, force)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _commit(tmp: Path, out: Path, force: bool) -> None:
    """Move ``tmp`` to ``out`` (the parent directory locked)."""
    if out.exists() or out.is_symlink():
        if not force:
            raise OutputExistsError(
                f"--out {out}: written by another run meanwhile; pass --force to overwrite it"
            )
        _check_replaceable(out)
        old = Path(tempfile.mkdtemp(prefix=f".{out.name[:200]}.old-", dir=out.parent))
        os.rename(out, old / "result")
        os.rename(tmp, out)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.rename(tmp, out)


@contextmanager
def atomic_output_file(out: str | Path, force: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside the file ``out`` (same suffix, so writers that go by
    the extension pick the format); on success it becomes ``out``, on failure it is
    removed. An existing ``out`` is an OutputExistsError unless ``force`` (a directory
    never is replaced); without ``force`` the final step is an exclusive link, so a
    concurrent run cannot be silently replaced. Permissions follow the umask."""
    out = Path(out)
    if not out.name or out.name in (".", "..") or "\0" in str(out):
        raise OutputError(f"--out {str(out)!r}: not a file name")
    if out.is_dir():
        raise OutputExistsError(f"--out {out}: is a directory; refusing to replace it")
    if (out.exists() or out.is_symlink()) and not force:
        raise OutputExistsError(f"--out {out}: exists; pass --force to overwrite it")
    _make_parent(out)
    try:
        fd, name = tempfile.mkstemp(
            prefix=f".{out.stem[:200]}.tmp-", suffix=out.suffix[:20], dir=out.parent
        )
    except OSError as exc:
        raise OutputError(f"--out {out}: cannot write in {out.parent}: {exc.strerror}") from None
    os.close(fd)
    tmp = Path(name)
    try:
        tmp.chmod(0o666 & ~_umask())  # mkstemp's 0600 would outlive the rename
        yield tmp
        if force:
            os.replace(tmp, out)
        else:
            try:
                os.link(tmp, out)  # fails if out appeared meanwhile
            except FileExistsError:
                raise OutputExistsError(
                    f"--out {out}: written by another run meanwhile; pass --force to overwrite it"
                ) from None
    finally:
        tmp.unlink(missing_ok=True)


def _plain(value: Any, key: str) -> Any:
    """JSON-ready copy of ``value`` (numpy converted); NonFiniteError naming the key."""
    if hasattr(value, "tolist") and not isinstance(value, str):
        value = value.tolist()
    if isinstance(value, dict):
        return {str(k): _plain(v, f"{key}.{k}" if key else str(k)) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v, f"{key}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, float) and not math.isfinite(value):
        raise NonFiniteError(f"summary key '{key}' = {value!r}: a non-finite result")
    if value is None or isinstance(value, bool | int | float | str):
        return value
    raise TypeError(f"summary key '{key}': not JSON serializable: {type(value).__name__}")


def json_text(data: dict[str, Any], indent: int = 2) -> str:
    """Strict JSON text of a dict (numpy converted); NonFiniteError naming the key of a
    nan or infinite value."""
    return json.dumps(_plain(data, ""), indent=indent, allow_nan=False)


def write_json(path: str | Path, data: dict[str, Any]) -> None:
    """Write a dict as strict, indented JSON (numpy scalars and arrays converted).

    NonFiniteError, before anything is written, if a value is nan or infinite.
    """
    text = json_text(data)
    Path(path).write_text(text + "\n")
