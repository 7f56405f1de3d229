"""Shared helper of the CLI tests (no tests here): run `modgait ARGS` in this process."""

from __future__ import annotations

import subprocess
from pathlib import Path

from tests.cli_inproc import cli


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """`modgait ARGS` (in `cwd`) through the console script's entry point, without a new interpreter's start-up:
    returncode, stdout and stderr as a subprocess would give them. Not for signals (use a real subprocess)."""
    res = cli(*args, cwd=cwd)
    if res.traceback is not None:
        raise AssertionError(f"modgait {' '.join(args)} raised:\n{res.traceback}")
    return subprocess.CompletedProcess(list(args), res.code, res.out, res.err)
