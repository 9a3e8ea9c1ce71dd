"""TOML files (robot, problem and study files): read, with one-line errors.

Beyond TOML's own grammar, a pmplan input file is checked for what no pmplan key
accepts and what would break a reader later: nesting deeper than ``MAX_DEPTH``,
integers beyond the range of a float, non-finite floats (nan, inf) and NUL or other
control characters in strings. Each is a ConfigError naming the file, the key (dotted,
with list indices) and the value.
"""

from __future__ import annotations

import math
import sys
import tomllib
from collections.abc import Mapping, Set
from pathlib import Path
from typing import Any, NoReturn

from pmplan.errors import ConfigError
from pmplan.io.files import read_text

__all__ = ["MAX_DEPTH", "TableReader", "read_toml"]

#: The deepest nesting of tables and arrays in any pmplan file (path.waypoints: 3).
MAX_DEPTH = 8

#: The largest magnitude an integer literal may have: beyond it float(x) overflows.
_MAX_INT = int(sys.float_info.max)


def read_toml(path: Path, kind: str) -> dict[str, Any]:
    """The parsed TOML file; ConfigError if it is unreadable, not TOML, or holds a value
    no pmplan file accepts (module docstring).

    kind: what the file should be ("robot", "problem"), for the message.
    """
    text = read_text(Path(path), kind)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(path, "<file>", str(path), f"not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(
            path, "<file>", str(path), f"nested too deeply (at most {MAX_DEPTH} levels)"
        ) from None
    _check_values(Path(path), "", data, 0)
    return data


def _check_values(path: Path, key: str, value: Any, depth: int) -> None:
    """ConfigError for the first value that no pmplan key accepts (module docstring)."""
    if depth > MAX_DEPTH:
        raise ConfigError(path, key, "...", f"nested too deeply (at most {MAX_DEPTH} levels)")
    if isinstance(value, dict):
        for k, v in value.items():
            _check_values(path, f"{key}.{k}" if key else str(k), v, depth + 1)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _check_values(path, f"{key}[{i}]", v, depth + 1)
    elif isinstance(value, bool):
        return
    elif isinstance(value, int):
        if abs(value) > _MAX_INT:
            shown = f"{str(value)[:12]}... ({len(str(abs(value)))} digits)"
            raise ConfigError(path, key, shown, "an integer beyond the range of a float")
    elif isinstance(value, float):
        if not math.isfinite(value):
            raise ConfigError(path, key, value, "expected a finite number")
    elif isinstance(value, str):
        if any(ord(c) < 32 and c not in "\t\n" or ord(c) == 127 for c in value):
            raise ConfigError(path, key, value, "a string holds a NUL or other control character")


class TableReader:
    """Typed access to a parsed TOML file, raising ConfigError naming file, key and value.

    sections: the known keys of each table (``table`` refuses any other key).
    """

    def __init__(self, path: Path, sections: Mapping[str, Set[str] | Mapping[str, Any]]):
        self.path = path
        self.sections = sections

    def fail(self, key: str, value: Any, reason: str) -> NoReturn:
        raise ConfigError(self.path, key, value, reason)

    def number(self, key: str, value: Any, positive: bool = False, nonneg: bool = False) -> float:
        """A finite int or float (not a bool) as float; optionally > 0 or >= 0."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(key, value, "expected a number")
        if not math.isfinite(value):
            self.fail(key, value, "expected a finite number")
        if positive and value <= 0:
            self.fail(key, value, "must be positive")
        if nonneg and value < 0:
            self.fail(key, value, "must be non-negative")
        return float(value)

    def table(self, data: dict[str, Any], name: str) -> dict[str, Any]:
        """data[name] ({} if absent), a table whose keys are all in sections[name]."""
        raw = data.get(name, {})
        if not isinstance(raw, dict):
            self.fail(name, raw, "expected a table")
        for key in raw:
            if key not in self.sections[name]:
                known = ", ".join(sorted(self.sections[name]))
                self.fail(f"{name}.{key}", raw[key], f"unknown key (known: {known})")
        return raw
