"""The ``pmplan`` command line: one subcommand per module of ``pmplan.cli``.

Every error a user can cause is printed as one line on stderr with exit status 2
(bad input) or 1 (a failed solve or check); no traceback, no half-written output.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings

from pmplan.errors import ConfigError, PmplanError, PoseError

#: Subcommand modules; each defines ``register(subparsers)`` setting ``func``.
COMMANDS = (
    "solve",
    "forces",
    "dme",
    "retime",
    "crosscheck",
    "reactions",
    "show",
    "animate",
    "codegen",
    "export",
    "track",
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
    parser = argparse.ArgumentParser(
        prog="pmplan", description="Model, plan and retime the 2PUR-PSR manipulator."
    )
    parser.add_argument("--version", action="version", version=f"pmplan {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"pmplan.cli.{name}").register(sub)
    return parser


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("pmplan")
    except PackageNotFoundError:  # pragma: no cover - a source tree without metadata
        return "0+unknown"


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"pmplan: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.showwarning = _show_warning
            return int(args.func(args) or 0)
    except (ConfigError, PoseError, FileExistsError) as exc:
        print(f"pmplan {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except PmplanError as exc:
        print(f"pmplan {args.command}: failed: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
