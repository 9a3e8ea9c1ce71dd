"""Robot presets shipped with pmplan (``pmplan/data/robots/*.toml``), loadable by name.

preset_path("paper")            # the paper's robot file
robot_file("paper")             # a preset name or a path -> the file
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from pmplan.errors import ConfigError

__all__ = ["PRESETS", "preset_path", "robot_file"]


def _robots_dir() -> Path:
    return Path(str(resources.files("pmplan") / "data" / "robots"))


#: Names of the shipped presets ("paper", "physical").
PRESETS: tuple[str, ...] = tuple(sorted(p.stem for p in _robots_dir().glob("*.toml")))


def preset_path(name: str) -> Path:
    """The robot file of preset ``name``; ConfigError naming the known presets otherwise."""
    if name not in PRESETS:
        raise ConfigError(
            "<preset>", "robot", name, f"no such robot preset (known: {', '.join(PRESETS)})"
        )
    return _robots_dir() / f"{name}.toml"


def robot_file(ref: str | Path, base: str | Path | None = None) -> Path:
    """The robot file that ``ref`` names: a preset name ("paper") or a path.

    A string without a path separator or suffix that names a preset is that preset;
    anything else is a path, relative to ``base`` (a directory) when given.
    """
    text = str(ref)
    if isinstance(ref, str) and text in PRESETS:
        return preset_path(text)
    path = Path(ref)
    if base is not None and not path.is_absolute():
        path = Path(base) / path
    return path
