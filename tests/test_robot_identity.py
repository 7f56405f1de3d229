"""A stored robot is content, not a path: absolute path + SHA-256 of the robot TOML and of the data of every
catalogue module it uses; later commands on a run use that robot or refuse, naming the file or module that changed.
Records of older versions (whole catalogue files) still open while those files are unchanged."""

from __future__ import annotations

import hashlib
import json
import re
import subprocess
import tomllib
from pathlib import Path

import pytest

import modgait
from modgait.core.errors import UserError
from modgait.deploy.checks import robot_of
from modgait.problem.config import ProblemConfig
from modgait.robot import catalogue as catalogue_module
from modgait.robot import identity as identity_module
from modgait.robot.catalogue import default_catalogue, parse_catalogue
from modgait.robot.config import toml_value
from modgait.robot.identity import check_robot_identity, robot_identity
from modgait.store.runstore import RunStore, RunWriter
from modgait.testing.synthetic import synthetic_trajectory
from tests.cli_support import run_cli

ROBOT_PKG = Path(__file__).resolve().parents[1] / "src" / "modgait" / "robot"
QUAD = ROBOT_PKG / "presets" / "quadruped.toml"
BUILTIN = "modgait:robot/catalogue.toml"
EXTRA = """[modules.body_mine]
type = "body"
mass_kg = 1.6
size_m = [0.34, 0.24, 0.07]
"""


def _canonical_sha(data: object) -> str:
    """SHA-256 of sorted-key compact JSON (the record's canonical form of one module's data)."""
    return hashlib.sha256(json.dumps(data, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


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


def test_identity_lists_the_toml_and_the_modules_it_uses_and_notices_an_edit(tmp_path: Path) -> None:
    robot = _robot(tmp_path)
    ident = robot_identity(str(robot))
    assert ident["version"] == 2 and ident["spec"] == str(robot) and ident["name"] == "quadruped"
    assert ident["files"] == [{"role": "robot TOML", "path": str(robot),
                               "sha256": hashlib.sha256(robot.read_bytes()).hexdigest()}]
    extra = str(robot.parent / "extra.toml")
    assert ident["catalogue"]["role"] == "catalogue modules"
    assert [(m["name"], m["source"]) for m in ident["catalogue"]["modules"]] == [
        ("body_mine", extra), ("cybergear_pivot", BUILTIN), ("cybergear_twister", BUILTIN), ("foot_rubber", BUILTIN),
        ("link_250", BUILTIN), ("link_300", BUILTIN), ("link_60", BUILTIN)]
    body = {"type": "body", "mass_kg": 1.6, "size_m": [0.34, 0.24, 0.07]}  # inertia_kgm2 left at its default
    assert ident["catalogue"]["modules"][0]["sha256"] == _canonical_sha(body)
    check_robot_identity(str(robot), ident, "here")  # unchanged: no error
    (robot.parent / "extra.toml").write_text(EXTRA.replace("mass_kg = 1.6", "mass_kg = 20.0"))
    with pytest.raises(UserError, match=r"here: the data of the catalogue module 'body_mine' \(in '.*/in/extra\.toml'"
                                        r"\) changed \(sha256 "):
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
    assert [f["role"] for f in meta["robot"]["files"]] == ["robot TOML"]
    assert meta["robot"]["catalogue"]["modules"][0] == {"name": "body_mine", "source": str(robot.parent / "extra.toml"),
                                                         "sha256": _canonical_sha({"type": "body", "mass_kg": 1.6,
                                                                                   "size_m": [0.34, 0.24, 0.07]})}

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
    want = f"the data of the catalogue module 'body_mine' (in '{robot.parent / 'extra.toml'}') changed"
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


# --------------------------------------------------------------------- a catalogue counts through the modules used
def _in_section(text: str, section: str, old: str, new: str) -> str:
    """`text` with the first `old` after the header `[section]` replaced by `new` (the edit must apply)."""
    head, sep, tail = text.partition(f"[{section}]\n")
    assert sep and old in tail, (section, old)
    return head + sep + tail.replace(old, new, 1)


def _edit_builtin(monkeypatch: pytest.MonkeyPatch, text: str) -> None:
    """The built-in catalogue as if its file held `text`: parsed (what robots are built of) and as bytes (what the
    legacy whole-file hash reads)."""
    assert text != (ROBOT_PKG / "catalogue.toml").read_text()
    parsed = parse_catalogue(tomllib.loads(text), "catalogue.toml")
    monkeypatch.setattr(catalogue_module, "default_catalogue", lambda: parsed)
    monkeypatch.setattr(identity_module, "default_catalogue", lambda: parsed)
    real = identity_module._package_file
    monkeypatch.setattr(identity_module, "_package_file",
                        lambda rel: (BUILTIN, text.encode()) if rel == "catalogue.toml" else real(rel))


def _legacy_record(spec: str, toml: Path, extra: Path | None = None) -> dict[str, object]:
    """What modgait stored before record version 2, computed here by hand: every file whole, one hash over them."""
    files = [("robot TOML", str(toml) if spec != "quadruped" else "modgait:robot/presets/quadruped.toml", toml),
             ("module catalogue", BUILTIN, ROBOT_PKG / "catalogue.toml")]
    files += [] if extra is None else [("extra catalogue", str(extra), extra)]
    listed = [{"role": r, "path": p, "sha256": hashlib.sha256(f.read_bytes()).hexdigest()} for r, p, f in files]
    combined = hashlib.sha256("\n".join(f"{f['role']}={f['sha256']}" for f in listed).encode()).hexdigest()
    return {"spec": spec, "name": "quadruped", "files": listed, "sha256": combined}


def test_an_edit_of_a_module_the_robot_does_not_use_keeps_its_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    ident = robot_identity("quadruped")  # twisters, pivots, links, foot: no roller
    legacy = _legacy_record("quadruped", QUAD)
    text = (ROBOT_PKG / "catalogue.toml").read_text()
    text = _in_section(text, "modules.cybergear_roller", "mass_kg = 0.36", "mass_kg = 0.5")
    text = _in_section(text, "modules.cybergear_roller.connector", "pull_out_n = 143.0", "pull_out_n = 90.0")
    text += '\n[modules.link_400]\ntype = "link"\nlength_m = 0.4\nradius_m = 0.014\nmass_kg = 0.15\n'
    _edit_builtin(monkeypatch, text)
    assert robot_identity("quadruped") == ident
    check_robot_identity("quadruped", ident, "RUN r")  # no error
    # a record of an older modgait hashed the whole file: that edit refuses it, and the message says why
    with pytest.raises(UserError, match=r"^RUN r: the module catalogue 'modgait:robot/catalogue\.toml' changed "
                                        r"\(sha256 .*older modgait, which hashed each catalogue whole"):
        check_robot_identity("quadruped", legacy, "RUN r")


@pytest.mark.parametrize(("section", "old", "new"), [
    ("modules.cybergear_pivot", "mass_kg = 0.32", "mass_kg = 0.33"),
    ("modules.cybergear_pivot.connector", "pull_out_n = 143.0", "pull_out_n = 150.0"),
])
def test_an_edit_of_a_used_module_refuses_naming_it(monkeypatch: pytest.MonkeyPatch, section: str, old: str,
                                                    new: str) -> None:
    ident = robot_identity("quadruped")
    _edit_builtin(monkeypatch, _in_section((ROBOT_PKG / "catalogue.toml").read_text(), section, old, new))
    before = next(m["sha256"] for m in ident["catalogue"]["modules"] if m["name"] == "cybergear_pivot")
    with pytest.raises(UserError, match=(
            r"^trajectory: the data of the catalogue module 'cybergear_pivot' \(in 'modgait:robot/catalogue\.toml'\) "
            rf"changed \(sha256 {before[:12]}\.\.\. then, [0-9a-f]{{12}}\.\.\. now\); the robot is not the one it was "
            r"made with; fix: restore module 'cybergear_pivot' in that catalogue, or start a new run")):
        check_robot_identity("quadruped", ident, "trajectory")


def test_the_extra_catalogue_counts_through_the_modules_used_too(tmp_path: Path) -> None:
    robot = _robot(tmp_path)
    extra = robot.parent / "extra.toml"
    ident = robot_identity(str(robot))
    foot = default_catalogue().modules["foot_rubber"].model_dump(exclude_defaults=True)
    same_foot = "[modules.foot_rubber]\n" + "".join(f"{k} = {toml_value(v)}\n" for k, v in foot.items())
    unused = '[modules.link_400]\ntype = "link"\nlength_m = 0.4\nradius_m = 0.014\nmass_kg = 0.15\n'
    extra.write_text(f"{EXTRA}\n{unused}\n{same_foot}friction = 1.0\n")  # the built-in foot's data, restated
    check_robot_identity(str(robot), ident, "here")  # another module, and the same data from another file
    extra.write_text(f"{EXTRA}\n{same_foot}friction = 0.8\n")
    with pytest.raises(UserError, match=rf"^here: the data of the catalogue module 'foot_rubber' \(in "
                                        rf"'{re.escape(str(extra))}'\) changed"):
        check_robot_identity(str(robot), ident, "here")
    extra.unlink()
    with pytest.raises(UserError, match=r"^here: its robot '.*' cannot be loaded any more \(robot: cannot read the "
                                        r"extra catalogue"):
        check_robot_identity(str(robot), ident, "here")


def test_a_legacy_record_opens_while_its_files_are_unchanged(tmp_path: Path) -> None:
    robot = _robot(tmp_path)
    extra = robot.parent / "extra.toml"
    legacy = _legacy_record(str(robot), robot, extra)
    check_robot_identity(str(robot), legacy, "here")
    problem = ProblemConfig(robot=str(robot)).model_dump(mode="json")
    RunWriter.create(tmp_path / "run", problem=problem, optimize={}, meta={"robot": legacy}, variables=["x"]).close()
    with RunStore(tmp_path / "run") as st:
        st.check_robot()  # a run of an earlier modgait
    traj = synthetic_trajectory(n_legs=4)
    traj.extra["robot"] = _legacy_record("quadruped", QUAD)
    assert robot_of(traj).n_legs == 4  # a trajectory file of an earlier modgait, at deploy

    # a tampered record, or an edit anywhere in a file it hashed, refuses, naming the file
    tampered = json.loads(json.dumps(legacy))
    tampered["files"][1]["sha256"] = "0" * 64
    with pytest.raises(UserError, match=r"^here: the module catalogue 'modgait:robot/catalogue\.toml' changed "
                                        r"\(sha256 000000000000\.\.\. then, "):
        check_robot_identity(str(robot), tampered, "here")
    traj.extra["robot"] = {**traj.extra["robot"], "sha256": "1" * 64}  # the files match, their hash does not
    with pytest.raises(UserError, match=r"robot 'quadruped' changed \(sha256 111111111111\.\.\. then"):
        robot_of(traj)
    extra.write_text(EXTRA + '\n[modules.link_400]\ntype = "link"\nlength_m = 0.4\nradius_m = 0.014\nmass_kg = 0.1\n')
    with RunStore(tmp_path / "run") as st, pytest.raises(UserError, match=rf"^RUN .*: the extra catalogue "
                                                                          rf"'{re.escape(str(extra))}' changed"):
        st.check_robot()
    check_robot_identity(str(robot), robot_identity(str(robot)), "here")  # a new record: that module is unused


def test_a_record_of_an_unknown_version_or_altered_refuses() -> None:
    with pytest.raises(UserError, match=r"^here: its robot record has version 3, which this modgait does not know "
                                        r"\(it writes 2\)"):
        check_robot_identity("quadruped", {**robot_identity("quadruped"), "version": 3}, "here")
    ident = robot_identity("quadruped")
    altered = {**ident, "catalogue": {**ident["catalogue"], "sha256": "2" * 64}}  # its modules as they are
    with pytest.raises(UserError, match=r"^here: robot 'quadruped' changed \(sha256 222222222222\.\.\. then"):
        check_robot_identity("quadruped", altered, "here")
