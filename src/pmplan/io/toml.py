"""TOML files (robot, problem and study files): read, with one-line errors."""

from __future__ import annotations

import tomllib
from pathlib import Path

from pmplan.errors import ConfigError

__all__ = ["read_toml"]


def read_toml(path: Path, kind: str) -> dict:
    """The parsed TOML file; ConfigError if it is missing, a directory or not TOML.

    kind: what the file should be ("robot", "problem"), for the message.
    """
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(path, "<file>", str(path), f"no such {kind} file") from None
    except IsADirectoryError:
        raise ConfigError(path, "<file>", str(path), f"is a directory, not a {kind} file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(path, "<file>", str(path), f"not valid TOML: {exc}") from None
