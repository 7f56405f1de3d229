"""Run the modgait CLI in-process (fast: one import of the stack) and check the bad-input contract."""

from __future__ import annotations

import contextlib
import io
import os
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path

from modgait.cli import main


@dataclass
class Result:
    """Exit code, stdout, stderr and, if an exception escaped main(), its traceback."""

    code: int
    out: str
    err: str
    traceback: str | None = None

    @property
    def err_lines(self) -> list[str]:
        return [ln for ln in self.err.strip().splitlines() if ln.strip()]


def cli(*args: str, cwd: Path | None = None) -> Result:
    """modgait ARGS in this process (SystemExit caught), in `cwd` if given."""
    out, err = io.StringIO(), io.StringIO()
    old, old_argv = os.getcwd(), sys.argv
    if cwd is not None:
        os.chdir(cwd)
    code: int = 0
    tb = None
    try:
        sys.argv = ["modgait", *(str(a) for a in args)]  # as the console script sees it (the run lock records it)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                main(sys.argv[1:])
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except Exception:  # noqa: BLE001 - the contract under test: nothing but SystemExit leaves main()
        tb = traceback.format_exc()
        code = -1
    finally:
        os.chdir(old)
        sys.argv = old_argv
    return Result(code, out.getvalue(), err.getvalue(), tb)


def assert_user_error(res: Result, *needles: str) -> str:
    """Exit 2, exactly one line on stderr containing every needle, no traceback; returns the line."""
    assert res.traceback is None, res.traceback
    assert res.code == 2, (res.code, res.err, res.out[-500:])
    assert "Traceback" not in res.err
    assert len(res.err_lines) == 1, res.err
    line = res.err_lines[0]
    assert line.startswith("error: "), line
    for n in needles:
        assert n in line, (n, line)
    return line


def snapshot(root: Path) -> dict[str, tuple[int, int]]:
    """Every file under root with its (size, mtime_ns): to show a command wrote nothing."""
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in sorted(root.rglob("*")) if p.is_file()}
