"""Every file write goes through core/atomic: a fresh mkstemp name (never a fixed temp name), fsync, rename."""

from __future__ import annotations

import ast
import os
from pathlib import Path

import pytest

import modgait
from modgait.core.atomic import atomic_path, atomic_write_bytes, atomic_write_text
from modgait.problem.config import ProblemConfig
from modgait.solution.plots import plot_solution
from modgait.solution.source import resolve_solution

SRC = Path(modgait.__file__).parent


def _trap(folder: Path, names: list[str]) -> Path:
    """A victim file and a symlink to it under each predictable temporary name in `folder`."""
    victim = folder.parent / f"victim-{folder.name}.txt"
    victim.write_text("precious")
    for n in names:
        (folder / n).symlink_to(victim)
    return victim


def test_writer_never_follows_a_planted_symlink(tmp_path: Path) -> None:
    d = tmp_path / "out"
    d.mkdir()
    victim = _trap(d, [".a.txt.tmp", ".a.tmp.txt", ".a.txt.tmp.txt"])
    atomic_write_text(d / "a.txt", "new")
    assert victim.read_text() == "precious"
    assert (d / "a.txt").read_text() == "new" and not (d / "a.txt").is_symlink()
    assert sorted(p.name for p in d.iterdir() if not p.is_symlink()) == ["a.txt"]  # no temp file left


def test_target_symlink_is_replaced_not_followed(tmp_path: Path) -> None:
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    link = tmp_path / "out.bin"
    link.symlink_to(victim)
    atomic_write_bytes(link, b"data")
    assert victim.read_text() == "precious" and not link.is_symlink() and link.read_bytes() == b"data"


def test_atomic_path_keeps_extension_and_cleans_up_on_error(tmp_path: Path) -> None:
    target = tmp_path / "v.mp4"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            assert tmp.parent == tmp_path and tmp.suffix == ".mp4" and tmp.name.startswith(".v.mp4.")
            tmp.write_text("partial")
            raise RuntimeError("writer failed")
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["v.mp4"]
    with atomic_path(target) as tmp:
        tmp.write_text("new")
    assert target.read_text() == "new" and [p.name for p in tmp_path.iterdir()] == ["v.mp4"]
    mask = os.umask(0)
    os.umask(mask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~mask  # an ordinary file mode, not mkstemp's 0600


def test_plot_gait_through_a_symlinked_folder_overwrites_nothing(tmp_path: Path) -> None:
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "sym").symlink_to(real)
    victim = _trap(real, [".gait.tmp.png", ".gait.png.tmp"])  # the old fixed temp name, and a guess at the new
    cfg = ProblemConfig.model_validate({"gait": {"pattern": "tripod"},
                                        "sim": {"settle_s": 0.2, "ramp_s": 0.2, "cycles": 1.0}})
    src = resolve_solution(None, None, lambda: cfg, set_expr="L=0.1,V=0.15,beta=0.6")
    plot_solution(src, tmp_path / "sym" / "gait.png", series=False)
    assert victim.read_text() == "precious"
    assert (real / "gait.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _calls(tree: ast.AST) -> list[tuple[int, str]]:
    """(line, what) for each call that writes a file by itself: open(.., 'w'/'a'/'x'), write_text/bytes,
    savefig to a path, os.replace/rename, Path.replace/rename, mkstemp."""
    out: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        f = node.func
        name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
        if name in ("write_text", "write_bytes", "replace", "rename", "mkstemp", "NamedTemporaryFile"):
            on_os = isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and f.value.id == "os"
            if name in ("replace", "rename") and not on_os and (len(node.args) != 1 or node.keywords):
                continue  # str.replace(a, b), dataclasses.replace(x, k=v): not a file rename
            out.append((node.lineno, name))
        elif name == "open":
            modes = [a.value for a in node.args[1:2] if isinstance(a, ast.Constant)]
            modes += [k.value.value for k in node.keywords if k.arg == "mode" and isinstance(k.value, ast.Constant)]
            if any(isinstance(m, str) and set(m) & set("wax+") for m in modes):
                out.append((node.lineno, "open for writing"))
        elif name == "savefig" and not (node.args and isinstance(node.args[0], ast.Name) and node.args[0].id == "buf"):
            out.append((node.lineno, "savefig to a path"))
    return out


def test_no_write_outside_the_atomic_writer() -> None:
    allowed = {SRC / "core" / "atomic.py"}
    found = []
    for p in sorted(SRC.rglob("*.py")):
        if p in allowed:
            continue
        for line, what in _calls(ast.parse(p.read_text(encoding="utf-8"))):
            found.append(f"{p.relative_to(SRC)}:{line}: {what}")
    # not files modgait writes: os.devnull opened to silence a C library's banner, and the empty probe file that
    # checks an output folder is writable before the work (removed at once)
    found = [f for f in found if not (f.startswith("sim/pybullet_backend.py") and "open for writing" in f)
             and not (f.startswith("core/outputs.py") and f.endswith("mkstemp"))]
    assert found == []
