"""`modgait deploy` end to end: dry run, refusal of unsafe trajectories, streaming to a fake controller."""

import json
import os
import subprocess
import sys
import tty

from modgait.core.trajectory_file import save_trajectory
from modgait.deploy.ports import FdPort
from modgait.testing.fake_controller import FakeLegController
from modgait.testing.synthetic import synthetic_trajectory

CLI = [sys.executable, "-m", "modgait", "deploy"]


def test_dry_run_encodes_every_frame(tmp_path):
    path = tmp_path / "t.json"
    save_trajectory(synthetic_trajectory(n_samples=20), path)
    res = subprocess.run([*CLI, str(path), "--dry-run", "--json"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["ok"] and out["dry_run"] and out["samples"] == 20 and out["frames_encoded"] >= 20 * 6


def test_unsafe_trajectory_refused_without_force(tmp_path):
    path = tmp_path / "fell.json"
    save_trajectory(synthetic_trajectory(n_samples=5, fell=True), path)
    res = subprocess.run([*CLI, str(path), "--dry-run"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "Traceback" not in res.stderr and "--force" in res.stderr
    res = subprocess.run([*CLI, str(path), "--dry-run", "--force"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr


def test_streams_to_a_fake_controller_over_a_pty(tmp_path):
    master, slave = os.openpty()
    tty.setraw(slave)
    path = tmp_path / "t.json"
    save_trajectory(synthetic_trajectory(n_legs=2, n_samples=10), path)
    ctrl = FakeLegController(FdPort(master), drop_every=4)
    th = ctrl.start_thread(timeout_s=30.0)
    res = subprocess.run([*CLI, str(path), "--port", os.ttyname(slave), "--json"], capture_output=True,
                         text=True, timeout=60)
    ctrl.stop()
    th.join(5)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["ok"] and out["samples_sent"] == 10 and out["retransmissions"] > 0
    report = ctrl.report()
    assert isinstance(report, dict)
