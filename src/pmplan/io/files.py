"""Reading an input file safely: every way a file can be unreadable is a ConfigError.

``read_text(path, kind)`` returns the decoded text of a robot, problem, study or
trajectory file, or raises ConfigError naming the file, what is wrong and the value:
missing, a directory or other non-regular file, a symlink loop, a name too long,
unreadable (permissions), larger than ``MAX_INPUT_BYTES``, not UTF-8, or holding a
NUL byte.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from pmplan.errors import ConfigError

__all__ = ["MAX_INPUT_BYTES", "read_text", "check_file_name"]

#: The largest input file read [bytes] (a 200,000-row trajectory CSV is about 40 MB).
MAX_INPUT_BYTES = 64 * 1024 * 1024

#: The longest file name most file systems accept [bytes, UTF-8].
MAX_NAME_BYTES = 255


def check_file_name(name: str) -> str | None:
    """Why ``name`` cannot be one file name (a result directory), or None if it can.

    A file name is not empty, not "." or "..", has no path separator, no NUL or other
    control character, no leading "-" or ".", and at most MAX_NAME_BYTES bytes.
    """
    if not isinstance(name, str) or not name:
        return "expected a non-empty file name"
    if name in (".", ".."):
        return "not a file name ('.' and '..' name directories)"
    if "/" in name or "\\" in name or (os.altsep and os.altsep in name):
        return "a file name has no path separator"
    if any(ord(c) < 32 or ord(c) == 127 for c in name):
        return "a file name has no control characters (NUL, newline, ...)"
    if name[0] in ".-":
        return "a file name does not start with '.' or '-'"
    try:
        size = len(name.encode("utf-8"))
    except UnicodeEncodeError:
        return "a file name must be valid UTF-8"
    if size > MAX_NAME_BYTES:
        return f"too long for a file name ({size} bytes, at most {MAX_NAME_BYTES})"
    return None


def _os_reason(exc: OSError, kind: str) -> str:
    reasons = {
        errno.ENOENT: f"no such {kind} file",
        errno.EISDIR: f"is a directory, not a {kind} file",
        errno.ELOOP: "a loop of symbolic links",
        errno.ENAMETOOLONG: "file name too long",
        errno.EACCES: "permission denied (cannot read it)",
        errno.EPERM: "permission denied (cannot read it)",
        errno.ENOTDIR: "a component of the path is not a directory",
    }
    return reasons.get(exc.errno or 0, f"cannot read it: {exc.strerror or exc}")


def read_bytes(path: Path, kind: str, max_bytes: int = MAX_INPUT_BYTES) -> bytes:
    """The content of a regular file of at most ``max_bytes`` bytes (ConfigError otherwise)."""
    if "\0" in str(path):
        raise ConfigError(path, "<file>", str(path), "a file name holds no NUL byte")
    try:
        st = os.stat(path)
    except OSError as exc:
        raise ConfigError(path, "<file>", str(path), _os_reason(exc, kind)) from None
    except ValueError as exc:  # e.g. a name os.stat refuses
        raise ConfigError(path, "<file>", str(path), f"not a file name: {exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise ConfigError(path, "<file>", str(path), f"is a directory, not a {kind} file")
    if not stat.S_ISREG(st.st_mode):
        raise ConfigError(path, "<file>", str(path), f"not a regular file (a {kind} file)")
    if st.st_size > max_bytes:
        raise ConfigError(
            path, "<size>", st.st_size, f"larger than {max_bytes} bytes: not a {kind} file"
        )
    try:
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise ConfigError(path, "<file>", str(path), _os_reason(exc, kind)) from None
    if len(data) > max_bytes:
        raise ConfigError(path, "<size>", len(data), f"larger than {max_bytes} bytes")
    return data


def read_text(path: Path, kind: str, max_bytes: int = MAX_INPUT_BYTES) -> str:
    """The UTF-8 text of a file (ConfigError if unreadable, too large, not UTF-8, or with
    a NUL byte); kind names what the file should be ("robot", "problem", "trajectory")."""
    data = read_bytes(path, kind, max_bytes)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        bad = data[exc.start : exc.start + 4]
        raise ConfigError(
            path, f"<line {line}>", bad, f"not UTF-8 text (a {kind} file is UTF-8)"
        ) from None
    if "\0" in text:
        line = text[: text.index("\0")].count("\n") + 1
        raise ConfigError(path, f"<line {line}>", "\\0", f"a NUL byte: not a {kind} file")
    return text
