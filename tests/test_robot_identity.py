"""A stored robot is content, not a path: absolute path + SHA-256 of the robot TOML and every
catalogue it pulls in; later commands on a run use that robot or refuse, naming the file that changed."""

from __future__ import annotations

import hashlib
import json
import re
import subprocess
from pathlib import Path

import pytest

import modgait
from modgait.core.errors import UserError
from modgait.problem.config import ProblemConfig
from modgait.robot.identity import check_robot_identity, robot_identity
from modgait.store.runstore import RunStore, RunWriter
from tests.cli_support import run_cli

QUAD = Path(__file__).resolve().parents[1] / "src" / "modgait" / "robot" / "presets" / "quadruped.toml"
EXTRA = """[modules.body_mine]
type = "body"
mass_kg = 1.6
size_m = [0.34, 0.24, 0.07]
"""


def _robot(folder: Path, payload_kg: float = 0.0) -> Path:
    """folder/in/r.toml: the quadruped on its own body module from an extra catalogue."""
    d = folder / "in"
    d.mkdir(parents=True)
    (d / "extra.toml").write_text(EXTRA)
    text = QUAD.read_text().replace('body = "body_quad"', f'body = "body_mine"\ncatalogue = "extra.toml"\n'
                                                          f'payload_kg = {payload_kg}')
    (d / "r.toml").write_text(text)
    return d / "r.toml"


def _modgait(cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return run_cli(*args, cwd=cwd)


def _error(res: subprocess.CompletedProcess[str]) -> str:
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    return res.stderr.strip()


def test_identity_lists_every_file_and_notices_an_edit(tmp_path: Path) -> None:
    robot = _robot(tmp_path)
    ident = robot_identity(str(robot))
    assert ident["spec"] == str(robot) and ident["name"] == "quadruped"
    assert [(f["role"], Path(f["path"]).name) for f in ident["files"]] == [
        ("robot TOML", "r.toml"), ("module catalogue", "catalogue.toml"), ("extra catalogue", "extra.toml")]
    assert ident["files"][2]["sha256"] == hashlib.sha256(EXTRA.encode()).hexdigest()
    check_robot_identity(str(robot), ident, "here")  # unchanged: no error
    (robot.parent / "extra.toml").write_text(EXTRA.replace("mass_kg = 1.6", "mass_kg = 20.0"))
    with pytest.raises(UserError, match=r"here: the extra catalogue '.*/in/extra\.toml' changed \(sha256 "):
        check_robot_identity(str(robot), ident, "here")
    assert robot_identity("hexapod")["files"][0]["path"] == "modgait:robot/presets/hexapod.toml"


def test_relative_robot_path_is_stored_absolute(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    robot = _robot(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert ProblemConfig(robot="in/r.toml").robot == str(robot)
    assert ProblemConfig(robot="hexapod").robot == "hexapod"


def test_run_keeps_its_robot_from_another_folder_and_refuses_an_edit(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    robot = _robot(a)
    _robot(b, payload_kg=3.0)  # another robot under the same relative path
    res = _modgait(a, "optimize", "--robot", "in/r.toml", "--gait", "trot", "--pop", "4", "--partitions", "1",
                   "--generations", "0", "--max-walk-s", "1", "--min-cycles", "0", "--runner", "serial",
                   "--no-progress", "--out", "run")
    assert res.returncode == 0, res.stderr
    with RunStore(a / "run") as st:
        meta, problem = st.meta(), st.problem()
    assert problem.robot == str(robot) and meta["robot"]["spec"] == str(robot)
    assert [f["role"] for f in meta["robot"]["files"]] == ["robot TOML", "module catalogue", "extra catalogue"]

    # from b (its own in/r.toml is 3 kg heavier) the run still means a's robot
    res = _modgait(b, "export-trajectory", str(a / "run"), "--solution", "0", "--rate", "100", "-o", "t.json")
    assert res.returncode == 0, res.stderr
    traj = json.loads((b / "t.json").read_text())
    assert traj["robot"] == str(robot) and traj["extra"]["robot"]["sha256"] == meta["robot"]["sha256"]
    run = modgait.load_run(a / "run")
    with RunStore(a / "run") as st:
        stored = st.solution(0).metrics
    assert json.dumps(run.evaluate(0).metrics.to_dict()) == json.dumps(stored)  # the API re-simulates it exactly

    # an edited extra catalogue (body 1.6 -> 20 kg) is another robot: export, resume, optimize and the API refuse it
    (robot.parent / "extra.toml").write_text(EXTRA.replace("mass_kg = 1.6", "mass_kg = 20.0"))
    want = f"the extra catalogue '{robot.parent / 'extra.toml'}' changed"
    assert want in _error(_modgait(b, "export-trajectory", str(a / "run"), "--solution", "0", "-o", "u.json"))
    assert not (b / "u.json").exists()
    with pytest.raises(UserError, match=re.escape(want)):
        run.evaluate(0)
    assert want in _error(_modgait(a, "resume", "run", "--no-progress"))
    assert want in _error(_modgait(a, "optimize", "--robot", "in/r.toml", "--gait", "trot", "--pop", "4",
                                   "--partitions", "1", "--generations", "0", "--max-walk-s", "1", "--min-cycles",
                                   "0", "--runner", "serial", "--no-progress", "--out", "run"))


def test_old_runs_with_a_relative_path_refuse_another_folders_robot(tmp_path: Path,
                                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    robot = _robot(a)
    _robot(b, payload_kg=3.0)
    problem = ProblemConfig(robot=str(robot)).model_dump(mode="json")
    problem["robot"] = "in/r.toml"  # what modgait stored before it stored absolute paths
    legacy = {"robot_sha256": hashlib.sha256(robot.read_bytes()).hexdigest()}
    RunWriter.create(a / "run", problem=problem, optimize={}, meta=legacy, variables=["x"]).close()
    monkeypatch.chdir(a)
    with RunStore(a / "run") as st:
        st.check_robot()  # the folder it was made in: the same file
    monkeypatch.chdir(b)
    with RunStore(a / "run") as st, pytest.raises(UserError, match="is not the one the run was made with"):
        st.check_robot()
