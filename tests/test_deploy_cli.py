"""`modgait deploy` end to end: dry run, refusal of unsafe trajectories, streaming to a fake controller."""

import json
import os
import subprocess
import sys
import tty

import pytest

from modgait.core.trajectory_file import save_trajectory
from modgait.deploy.ports import FdPort
from modgait.deploy.protocol import StatusFlag
from modgait.gait.params import parse_params
from modgait.problem.config import ProblemConfig
from modgait.problem.evaluator import Evaluator
from modgait.solution.trajectory import build_trajectory
from modgait.testing.fake_controller import FakeLegController
from modgait.testing.synthetic import synthetic_trajectory
from tests.cli_inproc import assert_user_error, cli

# Real ptys, threads and processes with millisecond deadlines (ACK timeouts, ESTOP and watchdog bounds): on a
# machine shared with other jobs a deadline can be missed; a test is rerun before it counts as failed.
pytestmark = pytest.mark.flaky(reruns=2, reruns_delay=1)

CLI = [sys.executable, "-m", "modgait", "deploy"]


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """A quadruped trot exported at 100 Hz (a gait that stands: deploy re-simulates it without --force)."""
    ev = Evaluator(ProblemConfig(robot="quadruped", gait={"pattern": "trot"}, sim={"cycles": 1.0}))
    x = parse_params(4, ev.default_x(), "L=0.1,V=0.15,H=0.12,beta=0.6", None)
    traj = build_trajectory(ev, x, 100.0, ev.evaluate(x[None])[0].metrics.to_dict())
    path = tmp_path_factory.mktemp("deploy") / "t.json"
    save_trajectory(traj, path)
    return path, traj


def test_dry_run_encodes_every_frame(exported):
    path, traj = exported
    res = cli("deploy", str(path), "--dry-run", "--json")  # in this process: nothing is streamed
    assert res.code == 0, res.traceback or res.err
    out = json.loads(res.out)
    assert out["ok"] and out["dry_run"] and out["samples"] == traj.n_samples
    assert out["frames_encoded"] == 4 * (traj.n_samples + 2) and out["robot"] == "quadruped"
    assert 0 < out["margins"]["torque_ratio"] < 1 and out["warnings"] == []


def test_unsafe_trajectory_refused_without_force(tmp_path):
    path = tmp_path / "fell.json"
    save_trajectory(synthetic_trajectory(n_samples=5, fell=True), path)
    assert_user_error(cli("deploy", str(path), "--dry-run"), "--force")
    res = cli("deploy", str(path), "--dry-run", "--force")
    assert res.code == 0, res.traceback or res.err
    assert "'fell' is true" in res.err and "deployed anyway (--force)" in res.err


def test_streams_to_a_fake_controller_over_a_pty(exported):
    path, traj = exported
    master, slave = os.openpty()
    tty.setraw(slave)
    clamped = StatusFlag.VELOCITY_CLAMPED | StatusFlag.START_CLAMPED  # as a firmware that clamped would say
    ctrl = FakeLegController(FdPort(master), drop_every=29, status_flags={3: int(clamped)})
    th = ctrl.start_thread(timeout_s=60.0)
    res = subprocess.run([*CLI, str(path), "--port", os.ttyname(slave), "--json"], capture_output=True,
                         text=True, timeout=90)
    ctrl.stop()
    th.join(5)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["ok"] and out["samples_sent"] == traj.n_samples and out["retransmissions"] > 0
    # the STATUS flags each leg reported after the stream: leg 3's clamps, nothing from the others
    assert out["controller_flags"] == {"1": [], "2": [], "3": ["VELOCITY_CLAMPED", "START_CLAMPED"], "4": []}
    assert out["warnings"] == ["leg 3: the controller reported VELOCITY_CLAMPED, START_CLAMPED (it clamped or "
                               "refused what it was sent: docs/protocol.md, STATUS flags)"]
    assert "warning: leg 3: the controller reported VELOCITY_CLAMPED, START_CLAMPED" in res.stderr
    report = ctrl.report()
    assert all(len(report["applied"][str(leg)]) == traj.n_samples for leg in traj.legs)
