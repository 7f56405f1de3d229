"""The run folder's writer lock: one `optimize` or `resume` at a time writes a run (docs/store.md).

`RUN/run.lock` is held with an exclusive `flock` for as long as a writer has the run open, and names its owner
(pid, host, start time, command). The kernel drops a flock when its process dies, however it dies (kill -9,
power loss of a client on a local disk), so a lock file left behind by a dead writer is stale and is taken
over. Where the file system offers no flock, the owner record decides: the same host and a live pid hold the
lock; a dead pid is stale; another host is trusted to be alive (the user removes the file if it is not).
"""

from __future__ import annotations

import errno
import fcntl
import json
import logging
import os
import socket
import sys
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from modgait.core.errors import UserError

LOCK_FILE = "run.lock"
log = logging.getLogger("modgait.store")
_NO_FLOCK = (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EINVAL, errno.ENOSYS)


def _read_owner(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _pid_alive(pid: Any) -> bool:
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # a process of another user: alive
        return True
    return True


def describe_owner(owner: dict[str, Any] | None) -> str:
    """'pid 123 on host h (modgait resume RUN, since 2025-01-01T10:00:00+00:00)' or 'another process'."""
    if not owner:
        return "another process"
    cmd = f"{owner.get('command')}, " if owner.get("command") else ""
    return f"pid {owner.get('pid')} on host {owner.get('host')} ({cmd}since {owner.get('since')})"


class RunLock:
    """Exclusive writer lock on a run folder; `acquire()` raises a one-line UserError naming the owner."""

    def __init__(self, run_dir: Path | str) -> None:
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / LOCK_FILE
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        """Whether this object holds the lock."""
        return self._fd is not None

    def acquire(self) -> RunLock:
        """Take the lock (the run folder must exist); UserError if another live writer holds it."""
        for _ in range(10):  # retried only when the file was replaced between open and flock
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                locked = self._flock(fd)
                if locked and not self._same_file(fd):
                    os.close(fd)
                    continue
            except BaseException:
                os.close(fd)
                raise
            self._fd = fd
            self._write_owner()
            return self
        raise UserError(f"RUN: could not lock {self.path} (it keeps being replaced); is another writer starting?")

    def _flock(self, fd: int) -> bool:
        """flock the file; True if flock works here. UserError if a live writer holds it."""
        try:
            for attempt in range(20):
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    owner = _read_owner(self.path)
                    # a dead owner's flock is gone: what holds the file now is a reader's brief look (lock_owner)
                    if attempt == 19 or (owner and not self._stale(owner)):
                        raise
                    time.sleep(0.025)
        except BlockingIOError:
            raise self._busy(_read_owner(self.path)) from None
        except OSError as exc:
            if exc.errno not in _NO_FLOCK:
                raise UserError(f"RUN: cannot lock {self.path}: {exc.strerror}") from None
            self._check_record()  # no flock on this file system: trust the owner record
            return False
        owner = _read_owner(self.path)
        if owner:
            log.info("took over the stale lock of %s (that writer has ended)", describe_owner(owner))
        return True

    @staticmethod
    def _stale(owner: dict[str, Any]) -> bool:
        """Whether an owner record names a process of this host that has ended."""
        return owner.get("host") == socket.gethostname() and not _pid_alive(owner.get("pid"))

    def _check_record(self) -> None:
        owner = _read_owner(self.path)
        if not owner:
            return
        if not self._stale(owner) and owner.get("pid") != os.getpid():
            raise self._busy(owner)
        log.info("took over the stale lock of %s (that process has ended)", describe_owner(owner))

    def _busy(self, owner: dict[str, Any] | None) -> UserError:
        return UserError(f"RUN: {self.run_dir} is being written by {describe_owner(owner)}; wait for it to end "
                         f"(a second writer would evaluate the same generations twice). If that process is gone, "
                         f"remove {self.path}")

    def _same_file(self, fd: int) -> bool:
        """Whether the locked file is still the one at the path (a releasing writer unlinks it)."""
        try:
            st = os.stat(self.path)
        except FileNotFoundError:
            return False
        mine = os.fstat(fd)
        return (st.st_dev, st.st_ino) == (mine.st_dev, mine.st_ino)

    def _write_owner(self) -> None:
        assert self._fd is not None
        record = {"pid": os.getpid(), "host": socket.gethostname(),
                  "since": datetime.now(UTC).isoformat(timespec="seconds"),
                  "command": " ".join(["modgait", *sys.argv[1:]])[:500]}
        data = (json.dumps(record) + "\n").encode()
        os.ftruncate(self._fd, 0)
        os.pwrite(self._fd, data, 0)
        os.fsync(self._fd)

    def release(self) -> None:
        """Remove the lock file and drop the lock (idempotent)."""
        if self._fd is None:
            return
        try:
            if self._same_file(self._fd):
                self.path.unlink(missing_ok=True)  # while still locked: the next writer opens a new file
        finally:
            os.close(self._fd)  # closing drops the flock
            self._fd = None

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def lock_owner(run_dir: Path | str) -> dict[str, Any] | None:
    """The owner record of a live writer of run_dir, or None when nobody writes it (a stale file counts as none)."""
    path = Path(run_dir) / LOCK_FILE
    if not path.is_file():
        return None
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return _read_owner(path) or {}
    except OSError:
        owner = _read_owner(path)
        alive = owner is not None and owner.get("host") == socket.gethostname() and _pid_alive(owner.get("pid"))
        return owner if alive or (owner is not None and owner.get("host") != socket.gethostname()) else None
    finally:
        os.close(fd)
    return None
