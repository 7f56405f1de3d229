"""A gait's trajectory as a ROS 2 bag (``export-trajectory --format ros2bag``), written with rosbags (no ROS needed).

The bag (rosbag2 folder: ``metadata.yaml`` + one sqlite3 file; ROS 2 Jazzy message definitions) holds the
trajectory that ``export-trajectory`` writes as JSON, sample for sample:

- ``/joint_trajectory_controller/joint_trajectory`` (``trajectory_msgs/msg/JointTrajectory``): the whole gait in
  one message at t = 0 (``header.stamp`` zero: a ros2_control joint-trajectory controller starts it on
  arrival); one point per sample with its positions, the velocities of the cubic spline through the samples
  (the interpolation ``replay-trajectory`` uses) and ``time_from_start`` = the sample time.
- ``/joint_states`` (``sensor_msgs/msg/JointState``): the same samples, one message each, stamped with the sample
  time, for robot_state_publisher / RViz / plotting (a real robot publishes its own: leave the topic out on play).
- ``/robot_description`` (``std_msgs/msg/String``, transient local): the URDF of ``export-model --format urdf``,
  whose joint names are the trajectory's.

The trajectory's metadata (gait, period, duty factor, objectives, constraint, source) is the bag's custom data
``modgait.trajectory`` (JSON).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Literal

import numpy as np
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from scipy.interpolate import CubicSpline

from modgait.core.atomic import atomic_dir
from modgait.core.errors import UserError
from modgait.core.jsonsafe import json_safe
from modgait.core.trajectory_file import FORMAT_V2, Trajectory
from modgait.problem.evaluator import cached_evaluator
from modgait.sim.urdf import to_urdf
from modgait.solution.source import SolutionSource, solution_metrics
from modgait.solution.trajectory import build_trajectory

TRAJECTORY_TOPIC = "/joint_trajectory_controller/joint_trajectory"
JOINT_STATES_TOPIC = "/joint_states"
DESCRIPTION_TOPIC = "/robot_description"
STORE = Stores.ROS2_JAZZY
BAG_VERSION: Literal[8] = 8
_ZERO = QosTime(0, 0)
_LATCHED = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, _ZERO, _ZERO,
               QosLiveliness.AUTOMATIC, _ZERO, False)


def _duration(ts: Any, t: float) -> Any:
    ns = int(round(t * 1e9))
    return ts.types["builtin_interfaces/msg/Duration"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _time(ts: Any, t: float) -> Any:
    ns = int(round(t * 1e9))
    return ts.types["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def spline_velocities(traj: Trajectory) -> np.ndarray:
    """Joint velocities (rad/s) at the samples: the derivative of the cubic spline through them (zero for < 4)."""
    if traj.n_samples < 4:
        return np.zeros_like(traj.q_rad)
    return np.asarray(CubicSpline(traj.t_s, traj.q_rad, axis=0).derivative()(traj.t_s), dtype=np.float64)


def trajectory_meta(traj: Trajectory) -> dict[str, Any]:
    """The trajectory's description without its samples (the bag's custom data)."""
    return {"format": f"{traj.format} as rosbag2", "robot": traj.robot, "gait": traj.gait,
            "terrain": traj.terrain, "rate_hz": traj.rate_hz, "period_s": traj.period_s,
            "duty_factor": traj.duty_factor, "cycles": traj.cycles, "joint_names": traj.joint_names,
            "objectives": traj.objectives, "constraint": traj.constraint, "fell": traj.fell,
            "success": traj.success, "walk_start_s": traj.extra.get("walk_start_s"),
            "source": traj.extra.get("source"),
            # legs of different joint counts: which joint is on which leg (a uniform robot's description unchanged)
            **({"leg_joint_counts": traj.leg_joint_counts, "joint_leg": traj.joint_leg}
               if traj.format == FORMAT_V2 else {})}


def write_ros2bag(traj: Trajectory, urdf: str, out: Path) -> dict[str, int]:
    """Write the bag folder `out` (a bag already there is replaced once the new one is complete); messages per topic."""
    out = Path(out)
    if out.exists() and not (out.is_dir() and (out / "metadata.yaml").is_file()):
        raise UserError(f"-o: '{out}' exists and is not a rosbag2 folder; choose a new folder name for the bag")
    ts = get_typestore(STORE)
    jt, pt = ts.types["trajectory_msgs/msg/JointTrajectory"], ts.types["trajectory_msgs/msg/JointTrajectoryPoint"]
    header, js, string = (ts.types["std_msgs/msg/Header"], ts.types["sensor_msgs/msg/JointState"],
                          ts.types["std_msgs/msg/String"])
    names = list(traj.joint_names)
    vel = spline_velocities(traj)
    empty = np.zeros(0, dtype=np.float64)
    with atomic_dir(out) as tmp:
        with Writer(tmp, version=BAG_VERSION, storage_plugin=StoragePlugin.SQLITE3) as w:
            c_desc = w.add_connection(DESCRIPTION_TOPIC, string.__msgtype__, typestore=ts,
                                      offered_qos_profiles=[_LATCHED])
            c_traj = w.add_connection(TRAJECTORY_TOPIC, jt.__msgtype__, typestore=ts)
            c_js = w.add_connection(JOINT_STATES_TOPIC, js.__msgtype__, typestore=ts)
            w.set_custom_data("modgait.trajectory", json.dumps(json_safe(trajectory_meta(traj))))
            w.write(c_desc, 0, ts.serialize_cdr(string(data=urdf), string.__msgtype__))
            points = [pt(positions=traj.q_rad[k].astype(np.float64), velocities=vel[k].astype(np.float64),
                         accelerations=empty, effort=empty, time_from_start=_duration(ts, float(t)))
                      for k, t in enumerate(traj.t_s)]
            msg = jt(header=header(stamp=_time(ts, 0.0), frame_id=""), joint_names=names, points=points)
            w.write(c_traj, 0, ts.serialize_cdr(msg, jt.__msgtype__))
            for k, t in enumerate(traj.t_s):
                m = js(header=header(stamp=_time(ts, float(t)), frame_id=""), name=names,
                       position=traj.q_rad[k].astype(np.float64), velocity=vel[k].astype(np.float64), effort=empty)
                w.write(c_js, int(round(float(t) * 1e9)), ts.serialize_cdr(m, js.__msgtype__))
    return {DESCRIPTION_TOPIC: 1, TRAJECTORY_TOPIC: 1, JOINT_STATES_TOPIC: traj.n_samples}


def export_ros2bag(src: SolutionSource, out: Path, rate_hz: float, cycles: int | None = None) -> dict[str, Any]:
    """Write the solution's trajectory (as ``export-trajectory`` builds it) as a rosbag2 folder."""
    if Path(out).suffix.lower() in (".json", ".csv", ".mcap", ".db3"):
        raise UserError(f"-o: '{out}' names a file; a rosbag2 is a folder: give a folder name, e.g. gait_bag")
    ev = cached_evaluator(src.cfg)
    traj = build_trajectory(ev, src.x, rate_hz, solution_metrics(ev, src), cycles, source=src.origin)
    topics = write_ros2bag(traj, to_urdf(ev.robot, capsules="split"), Path(out))
    return {"path": str(out), "format": "ros2bag", "rate_hz": traj.rate_hz, "samples": traj.n_samples,
            "cycles": traj.cycles, "period_s": traj.period_s, "duty_factor": traj.duty_factor,
            "objectives": traj.objectives, "constraint": traj.constraint,
            "clamped_targets": traj.extra["clamped_targets"], "topics": topics}
