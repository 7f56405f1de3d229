"""The typer application every command module registers its commands on, and the entry point around it."""

from __future__ import annotations

import sys
from collections.abc import Sequence

import typer

from modgait.core.errors import UserError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Load-aware multi-objective gait generation for legged modular robots.")


def _fail(message: str) -> None:
    """Print one `error:` line to stderr (whitespace and newlines folded) and exit with code 2."""
    print("error: " + " ".join(message.split()), file=sys.stderr)
    sys.exit(2)


def _usage_line(exc: typer.TyperException) -> str:
    """A typer/click usage error (unknown option or command, bad or missing value) as one line."""
    ctx = getattr(exc, "ctx", None)
    where = str(ctx.command_path) if ctx is not None else "modgait"
    return f"{where}: {exc.format_message()} (see `{where} --help`)"


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point: bad input (user errors, unknown options, bad values) prints one line to stderr, exit code 2.

    `argv` defaults to sys.argv[1:]. A command's own exit code (typer.Exit, SystemExit) is passed on; Ctrl-C
    exits with 130.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    if not args:  # the help, and a one-line error: a missing command is a usage mistake
        app(args=["--help"], prog_name="modgait", standalone_mode=False)
        _fail("modgait: no command given; choose one of the commands above")
    try:
        rv = app(args=args, prog_name="modgait", standalone_mode=False)
    except UserError as exc:
        _fail(str(exc))
    except typer.TyperException as exc:
        _fail(_usage_line(exc))
    except (typer.Abort, KeyboardInterrupt):
        print("interrupted", file=sys.stderr)
        sys.exit(130)
    sys.exit(rv if isinstance(rv, int) else 0)
