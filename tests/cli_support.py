"""Shared helper of the CLI tests (no tests here): run `modgait ARGS` in this process."""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from pathlib import Path

from modgait.cli import main


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """`modgait ARGS` (in `cwd`) through the console script's entry point, without a new interpreter's start-up:
    returncode, stdout and stderr as a subprocess would give them. Not for signals (use a real subprocess)."""
    out, err = io.StringIO(), io.StringIO()
    old_cwd, old_argv = Path.cwd(), sys.argv
    code = 0
    try:
        if cwd is not None:
            os.chdir(cwd)
        sys.argv = ["modgait", *args]
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            main()
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    finally:
        os.chdir(old_cwd)
        sys.argv = old_argv
    return subprocess.CompletedProcess(list(args), code, out.getvalue(), err.getvalue())
