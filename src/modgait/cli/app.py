"""The typer application every command module registers its commands on, and the entry point around it."""

from __future__ import annotations

import sys

import typer

from modgait.core.errors import UserError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Load-aware multi-objective gait generation for legged modular robots.")


def main() -> None:
    """Entry point: user errors print one line to stderr and exit with code 2, no traceback."""
    try:
        app()  # standalone: click reports usage errors itself (exit code 2)
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        sys.exit(130)
