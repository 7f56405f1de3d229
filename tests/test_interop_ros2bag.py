"""export-trajectory --format ros2bag: read back with rosbags, the JointTrajectory reproduces the exported file."""

from __future__ import annotations

import contextlib
import io
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from ruamel.yaml import YAML  # rosbags' own YAML reader
from scipy.interpolate import CubicSpline

from modgait.cli import main
from modgait.core.trajectory_file import load_trajectory

ARGS = ("--robot", "quadruped", "--gait", "trot", "--max-walk-s", "1.0", "--set", "H=0.2", "--rate", "100")


def _cli(*args: str) -> tuple[int, str]:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), pytest.raises(SystemExit) as ex:
        main(list(args))
    return int(ex.value.code or 0), buf.getvalue()


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict]:
    d = tmp_path_factory.mktemp("bag")
    code, out = _cli("export-trajectory", *ARGS, "--format", "ros2bag", "-o", str(d / "gait_bag"), "--json")
    assert code == 0
    code, _ = _cli("export-trajectory", *ARGS, "-o", str(d / "gait.json"))
    assert code == 0
    return d / "gait_bag", d / "gait.json", json.loads(out)


def _read(bag: Path) -> dict[str, list]:
    ts = get_typestore(Stores.ROS2_JAZZY)
    out: dict[str, list] = {}
    with Reader(bag) as r:
        for conn, stamp, raw in r.messages():
            out.setdefault(conn.topic, []).append((conn.msgtype, stamp, ts.deserialize_cdr(raw, conn.msgtype)))
    return out


def test_joint_trajectory_reproduces_the_export(exported) -> None:
    bag, js_path, res = exported
    traj = load_trajectory(js_path)
    msgs = _read(bag)
    assert set(msgs) == {"/joint_trajectory_controller/joint_trajectory", "/joint_states",
                                       "/robot_description"}
    (mtype, stamp, jt), = msgs["/joint_trajectory_controller/joint_trajectory"]
    assert mtype == "trajectory_msgs/msg/JointTrajectory" and stamp == 0
    assert list(jt.joint_names) == traj.joint_names
    assert jt.header.stamp.sec == 0 and jt.header.stamp.nanosec == 0  # start on arrival
    assert len(jt.points) == traj.n_samples == res["samples"]
    q = np.array([p.positions for p in jt.points])
    np.testing.assert_array_equal(q, traj.q_rad)
    t = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in jt.points])
    np.testing.assert_allclose(t, traj.t_s, rtol=0, atol=1e-9)
    # velocities: the derivative of the cubic spline through the samples (checked by central differences)
    v = np.array([p.velocities for p in jt.points])
    fd = (traj.q_rad[2:] - traj.q_rad[:-2]) / (traj.t_s[2:] - traj.t_s[:-2])[:, None]
    spline = CubicSpline(traj.t_s, traj.q_rad, axis=0).derivative()(traj.t_s)
    np.testing.assert_allclose(v, spline, rtol=0, atol=1e-12)
    assert np.abs(v[1:-1] - fd).max() < 0.05 * np.abs(fd).max()


def test_joint_states_and_description(exported) -> None:
    bag, js_path, _ = exported
    traj = load_trajectory(js_path)
    msgs = _read(bag)
    states = msgs["/joint_states"]
    assert len(states) == traj.n_samples
    assert all(m == "sensor_msgs/msg/JointState" for m, _, _ in states)
    stamps = np.array([s for _, s, _ in states])
    np.testing.assert_array_equal(stamps, np.rint(traj.t_s * 1e9).astype(np.int64))
    np.testing.assert_array_equal(np.array([m.position for _, _, m in states]), traj.q_rad)
    assert all(list(m.name) == traj.joint_names for _, _, m in states)
    (_, _, desc), = msgs["/robot_description"]
    urdf = ET.fromstring(desc.data)
    revolute = [j.get("name") for j in urdf.iter("joint") if j.get("type") == "revolute"]
    assert revolute == traj.joint_names  # the joint names are the URDF's
    custom = YAML(typ="safe").load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["custom_data"]
    meta = json.loads(custom["modgait.trajectory"])
    assert meta["period_s"] == traj.period_s and meta["objectives"] == traj.objectives


def test_replaces_a_bag_but_nothing_else(exported, tmp_path: Path) -> None:
    bag = tmp_path / "b"
    assert _cli("export-trajectory", *ARGS, "--format", "ros2bag", "-o", str(bag))[0] == 0
    assert _cli("export-trajectory", *ARGS, "--format", "ros2bag", "-o", str(bag))[0] == 0  # over a bag: fine
    assert (bag / "metadata.yaml").is_file()
    other = tmp_path / "notabag"
    other.mkdir()
    (other / "keep.txt").write_text("x")
    assert _cli("export-trajectory", *ARGS, "--format", "ros2bag", "-o", str(other))[0] == 2
    assert [p.name for p in other.iterdir()] == ["keep.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b", "notabag"]  # no temporary folder left
    assert _cli("export-trajectory", *ARGS, "--format", "yaml", "-o", str(tmp_path / "x"))[0] == 2
    assert _cli("export-trajectory", *ARGS, "--format", "ros2bag", "--check", "-o", str(tmp_path / "y"))[0] == 2
