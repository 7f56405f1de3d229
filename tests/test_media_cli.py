"""Bad input to render / plot-gait / export-trajectory / replay-trajectory: one line on stderr, exit code 2."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from modgait.cli import main


def _run(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    monkeypatch.setattr(sys, "argv", ["modgait", *args])
    try:
        main()
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def _user_error(res: tuple[int, str, str], *needles: str) -> None:
    code, _, err = res
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in lines[0], lines[0]


@pytest.fixture
def run(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]):
    return lambda *a: _run(monkeypatch, capsys, *a)


def test_bad_size_and_formats(run, tmp_path: Path) -> None:
    o = str(tmp_path / "v.mp4")
    _user_error(run("render", "--size", "640by480", "-o", o), "--size", "640x480")
    _user_error(run("render", "--size", "161x120", "-o", o), "--size", "even")
    _user_error(run("render", "--size", "4000x3000", "-o", o), "--size")
    _user_error(run("render", "-o", str(tmp_path / "v.avi")), "-o", ".avi", ".mp4")
    _user_error(run("render", "--fps", "0", "-o", o), "--fps")
    _user_error(run("plot-gait", "-o", str(tmp_path / "g.jpg")), "-o", ".png")
    _user_error(run("export-trajectory", "-o", str(tmp_path / "t.txt")), "-o", ".json", ".csv")
    _user_error(run("export-trajectory", "--rate", "0", "-o", str(tmp_path / "t.json")), "--rate")
    _user_error(run("export-trajectory", "--set", "H=9", "-o", str(tmp_path / "t.json")), "H")
    assert not any(tmp_path.iterdir())


def test_bad_solution_source(run, tmp_path: Path) -> None:
    o = str(tmp_path / "t.json")
    _user_error(run("export-trajectory", str(tmp_path / "nope"), "--solution", "3", "-o", o), "RUN", "nope")
    _user_error(run("export-trajectory", "--solution", "3", "-o", o), "--solution", "RUN")
    _user_error(run("export-trajectory", str(tmp_path), "-o", o), "--solution")
    _user_error(run("render", str(tmp_path), "--solution", "1", "--robot", "hexapod", "-o", "x.mp4"), "--robot")


def test_unknown_solution_id(run, tmp_path: Path) -> None:
    pytest.importorskip("modgait.store.runstore")
    from modgait.gait.params import variable_names
    from modgait.problem.config import ProblemConfig
    from modgait.store.runstore import RunWriter

    cfg = ProblemConfig()
    RunWriter.create(tmp_path / "run", problem=cfg.model_dump(mode="json"), optimize={}, meta={},
                     variables=variable_names(6)).close()
    _user_error(run("plot-gait", str(tmp_path / "run"), "--solution", "7", "-o", str(tmp_path / "g.png")), "7")


def test_export_check_and_replay_cli(run, tmp_path: Path) -> None:
    p = tmp_path / "t.json"
    code, out, _ = run("export-trajectory", "--set", "L=0.1,V=0.15", "--max-walk-s", "1.5", "--rate", "100",
                       "--check", "-o", str(p))
    assert code == 0 and "within 2 %" in out and p.exists()
    code, out, _ = run("replay-trajectory", str(p), "--json")
    res = json.loads(out)
    assert code == 0 and res["within"] and res["rate_hz"] == 100.0 and res["control_hz"] == 240.0
    _user_error(run("replay-trajectory", str(tmp_path / "missing.json")), "missing.json")
    _user_error(run("replay-trajectory", str(p), "--interp", "spline"), "--interp")
