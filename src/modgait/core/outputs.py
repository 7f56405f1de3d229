"""Output paths are checked before the work: a file that cannot be written fails in a second, not after a run.

A command that writes `-o/--out/--csv/--params-out` checks its targets first (``check_output_file`` /
``check_output_folder``): not a folder where a file is wanted (or a file where a folder is), no device or
other special file to be replaced, and a folder in which a file can actually be created (probed with a
temporary file that is removed at once, so permissions, read-only mounts and full disks all show up here).
"""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

from modgait.core.errors import UserError


def _existing_ancestor(path: Path) -> Path:
    """The nearest folder above `path` that exists (the writer creates the folders below it)."""
    p = path.parent
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _probe_folder(folder: Path, flag: str, target: Path) -> None:
    """UserError unless a file can be created in `folder`."""
    if not folder.is_dir():
        raise UserError(f"{flag}: cannot write {target}: {folder} is not a folder")
    try:
        fd, name = tempfile.mkstemp(dir=folder, prefix=".modgait-probe-")
    except OSError as exc:
        raise UserError(f"{flag}: cannot write {target}: {exc.strerror or exc} in {folder}; choose another path"
                        ) from None
    os.close(fd)
    os.unlink(name)


def check_output_file(path: Path | str, flag: str, suffixes: tuple[str, ...] = ()) -> Path:
    """`path` as a file output of `flag`: UserError if it is a folder, a special file, wrongly named or unwritable.

    `suffixes` (e.g. ('.png', '.pdf')) are the accepted extensions, case-insensitive; empty: any.
    """
    path = Path(path)
    if path.is_dir():
        raise UserError(f"{flag}: {path} is a folder; give a file name")
    if suffixes and path.suffix.lower() not in suffixes:
        raise UserError(f"{flag}: '{path}' must end in {' or '.join(suffixes)}")
    if path.exists() or path.is_symlink():
        mode = path.lstat().st_mode
        if not (stat.S_ISREG(mode) or stat.S_ISLNK(mode)):
            raise UserError(f"{flag}: {path} exists and is not a regular file; give a file name")
    _probe_folder(_existing_ancestor(path), flag, path)
    return path


def check_output_folder(path: Path | str, flag: str) -> Path:
    """`path` as a folder output of `flag`: UserError if it is a file or it (or its nearest parent) is unwritable."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UserError(f"{flag}: {path} is a file; give a folder")
    _probe_folder(path if path.is_dir() else _existing_ancestor(path), flag, path)
    return path
