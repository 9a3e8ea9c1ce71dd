"""The ``pmplan`` command line (``pmplan.cli.app``); one module per subcommand."""

from pmplan.cli.app import build_parser, main

__all__ = ["build_parser", "main"]
