"""The run folder's writer lock and the folder policy for non-run folders."""

from __future__ import annotations

import errno
import json
import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from modgait.core.errors import UserError
from modgait.store import lock as lockmod
from modgait.store.lock import LOCK_FILE, RunLock, lock_owner
from tests.cli_inproc import assert_user_error, cli, snapshot


def test_second_lock_is_refused_with_the_owner_named(tmp_path: Path):
    with RunLock(tmp_path) as first:
        owner = json.loads((tmp_path / LOCK_FILE).read_text())
        assert owner["pid"] == os.getpid() and owner["host"] == socket.gethostname() and owner["since"]
        assert lock_owner(tmp_path) == owner
        with pytest.raises(UserError, match=f"being written by pid {os.getpid()} on host"):
            RunLock(tmp_path).acquire()
        assert first.held
    assert not (tmp_path / LOCK_FILE).exists() and lock_owner(tmp_path) is None
    RunLock(tmp_path).acquire().release()  # free again


def test_stale_lock_file_of_a_dead_writer_is_taken_over(tmp_path: Path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = {"pid": int(dead.stdout), "host": socket.gethostname(), "since": "2020-01-01T00:00:00+00:00"}
    (tmp_path / LOCK_FILE).write_text(json.dumps(stale))
    assert lock_owner(tmp_path) is None  # nobody holds the flock
    with RunLock(tmp_path):
        assert json.loads((tmp_path / LOCK_FILE).read_text())["pid"] == os.getpid()


@pytest.mark.parametrize("case", ["dead", "alive", "other-host"])
def test_without_flock_the_owner_record_decides(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, case: str):
    def no_flock(fd: int, op: int) -> None:
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(lockmod.fcntl, "flock", no_flock)
    dead = int(subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                              text=True).stdout)
    pid, host = {"dead": (dead, socket.gethostname()), "alive": (os.getppid(), socket.gethostname()),
                 "other-host": (1, "elsewhere.invalid")}[case]
    (tmp_path / LOCK_FILE).write_text(json.dumps({"pid": pid, "host": host, "since": "x"}))
    if case == "dead":
        RunLock(tmp_path).acquire().release()
    else:
        with pytest.raises(UserError, match=f"pid {pid} on host {host}"):
            RunLock(tmp_path).acquire()


def _wait_for(cond, timeout_s: float = 60.0) -> None:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout_s:
            raise AssertionError("timed out")
        time.sleep(0.1)


def _generations(run: Path) -> int:
    try:
        with sqlite3.connect(f"file:{run / 'run.sqlite'}?mode=ro", uri=True) as c:
            return int(c.execute("SELECT COUNT(*) FROM generations").fetchone()[0])
    except sqlite3.Error:
        return 0


@pytest.mark.slow
def test_second_writer_is_refused_while_optimize_runs_then_kill9_leaves_a_stale_lock(tmp_path: Path):
    run = tmp_path / "run"
    args = ["optimize", "--robot", "quadruped", "--gait", "trot", "--max-walk-s", "0.5", "--min-cycles", "0",
            "--pop", "6", "--partitions", "2", "--generations", "400", "--runner", "serial", "--no-progress",
            "--out", str(run)]
    proc = subprocess.Popen([sys.executable, "-m", "modgait", *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, cwd=tmp_path)
    try:
        _wait_for(lambda: _generations(run) >= 1)
        owner = (run / LOCK_FILE).read_text()
        line = assert_user_error(cli("resume", run, "--no-progress"), f"being written by pid {proc.pid}",
                                 "modgait optimize")
        assert "remove" in line
        assert_user_error(cli(*args), f"being written by pid {proc.pid}")
        with sqlite3.connect(f"file:{run / 'run.sqlite'}?mode=ro", uri=True) as c:
            meta = json.loads(c.execute("SELECT value FROM run WHERE key = 'meta'").fetchone()[0])
        assert "resumed" not in meta  # the refused writers left no trace
        assert (run / LOCK_FILE).read_text() == owner
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    assert (run / LOCK_FILE).exists() and lock_owner(run) is None  # stale: the kernel dropped the flock
    from modgait.store.runstore import RunWriter

    RunWriter(run).close()  # takes the stale lock over, and releases it
    assert not (run / LOCK_FILE).exists()


# ---------------------------------------------------------------- item 8: --out on a folder that is not a run
TINY = ["--robot", "quadruped", "--gait", "trot", "--max-walk-s", "0.5", "--min-cycles", "0", "--pop", "6",
        "--partitions", "2", "--generations", "0", "--runner", "serial", "--no-progress"]


def test_optimize_refuses_a_non_empty_folder_that_is_not_a_run(tmp_path: Path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "summary.md").write_text("my notes")
    (out / "pareto.csv").write_text("a,b\n1,2\n")
    before = snapshot(tmp_path)
    assert_user_error(cli("optimize", *TINY, "--out", out), "not a run folder", "pareto.csv", "--force")
    assert snapshot(tmp_path) == before


@pytest.mark.slow
def test_optimize_empty_folder_and_force(tmp_path: Path):
    empty = tmp_path / "empty"
    empty.mkdir()
    res = cli("optimize", *TINY, "--out", empty, "--json")
    assert res.code == 0, res.err
    assert {"run.sqlite", "pareto.csv", "summary.md"} <= {p.name for p in empty.iterdir()}
    assert not (empty / LOCK_FILE).exists()
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("kept")
    res = cli("optimize", *TINY, "--out", mine, "--force", "--json")
    assert res.code == 0, res.err
    assert (mine / "notes.txt").read_text() == "kept" and (mine / "run.sqlite").is_file()
