import json

import numpy as np
import pytest

from modgait.core.errors import UserError
from modgait.core.trajectory_file import (
    Limits,
    Trajectory,
    load_trajectory,
    meta_path_for,
    save_trajectory,
)
from modgait.testing.synthetic import synthetic_trajectory


def _example_dict() -> dict:
    return synthetic_trajectory(n_legs=4, n_samples=5).to_dict()


def test_json_round_trip_is_exact(tmp_path):
    traj = synthetic_trajectory(n_samples=40)
    p = save_trajectory(traj, tmp_path / "sub" / "gait.json")
    assert p.exists()
    assert [x.name for x in p.parent.iterdir()] == ["gait.json"]  # no temp files left
    raw = json.loads(p.read_text())
    assert raw["format"] == "modgait-trajectory/1" and len(raw["q_rad"]) == 40
    back = load_trajectory(p)
    assert np.array_equal(back.t_s, traj.t_s) and np.array_equal(back.q_rad, traj.q_rad)
    assert back.metadata() == traj.metadata()


def test_csv_round_trip_with_sidecar(tmp_path):
    traj = synthetic_trajectory(n_samples=12)
    p = save_trajectory(traj, tmp_path / "gait.csv")
    meta = json.loads(meta_path_for(p).read_text())
    assert meta_path_for(p).name == "gait.meta.json" and meta["data_file"] == "gait.csv"
    lines = p.read_text().splitlines()
    assert lines[0].split(",") == ["t_s", *traj.joint_names] and len(lines) == 13
    back = load_trajectory(p)
    assert np.array_equal(back.q_rad, traj.q_rad) and back.joint_leg == traj.joint_leg


def test_constructor_accepts_limits_dict_and_lists():
    d = _example_dict()
    traj = Trajectory(**{k: v for k, v in d.items()})
    assert isinstance(traj.limits, Limits) and traj.q_rad.shape == (5, 12)
    assert traj.legs == [1, 2, 3, 4] and traj.leg_columns(2) == [3, 4, 5]


def test_missing_key_names_the_field(tmp_path):
    d = _example_dict()
    del d["joint_leg"]
    p = tmp_path / "t.json"
    p.write_text(json.dumps(d))
    with pytest.raises(UserError, match="'joint_leg'.*missing"):
        load_trajectory(p)


def test_missing_limit_key_and_bad_shapes(tmp_path):
    p = tmp_path / "t.json"
    d = _example_dict()
    del d["limits"]["kp"]
    p.write_text(json.dumps(d))
    with pytest.raises(UserError, match=r"limits\.kp"):
        load_trajectory(p)
    d = _example_dict()
    d["q_rad"][2] = d["q_rad"][2][:-1]
    p.write_text(json.dumps(d))
    with pytest.raises(UserError, match="q_rad"):
        load_trajectory(p)
    d = _example_dict()
    d["t_s"][3] += 0.5
    p.write_text(json.dumps(d))
    with pytest.raises(UserError, match="t_s.*rate_hz"):
        load_trajectory(p)
    d = _example_dict()
    d["joint_leg"][0] = 2
    p.write_text(json.dumps(d))
    with pytest.raises(UserError, match="joint_leg"):
        load_trajectory(p)
    d = _example_dict()
    d["limits"]["position_rad"] = [[1, 0]] * 12
    p.write_text(json.dumps(d))
    with pytest.raises(UserError, match="position_rad"):
        load_trajectory(p)


def test_file_errors_are_user_errors(tmp_path):
    with pytest.raises(UserError, match="not found"):
        load_trajectory(tmp_path / "nope.json")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(UserError, match="invalid JSON"):
        load_trajectory(tmp_path / "bad.json")
    with pytest.raises(UserError, match="format"):
        save_trajectory(synthetic_trajectory(), tmp_path / "x.txt")
