"""MuJoCo vs PyBullet: standing within 0.05 stability / 5 % load of each other; 20 random gaits per robot agree."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import spearmanr

from tests.test_engines_smoke import ROBOTS, hand_load_with_grf, standing

AGREEMENT = Path(__file__).resolve().parents[1] / "benchmarks" / "engine_agreement.py"


@pytest.mark.parametrize("robot", list(ROBOTS))
def test_standing_engines_agree(robot):
    ev, mj = standing("mujoco", robot)
    _, pb = standing("pybullet", robot)
    assert abs(mj.metrics.stability - pb.metrics.stability) < 0.05
    assert pb.metrics.load == pytest.approx(mj.metrics.load, rel=0.05)
    for e in (mj, pb):
        assert abs(e.metrics.stability - 1.0) < 0.05
        assert e.metrics.load == pytest.approx(hand_load_with_grf(ev.robot, e.trace), rel=0.01)
    # same initial pose and PD law: the standing postures agree to a few millimetres
    assert np.abs(mj.trace.com[-1] - pb.trace.com[-1]).max() < 0.003
    assert np.abs(mj.trace.foot_pos[-1] - pb.trace.foot_pos[-1]).max() < 0.003


def _agreement_module():
    spec = importlib.util.spec_from_file_location("engine_agreement", AGREEMENT)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
@pytest.mark.parametrize("robot", list(ROBOTS))
def test_random_gaits_engines_agree(robot):
    pair = _agreement_module().run_pair(robot, n=20, seed=7, max_walk_s=4.0, workers=2)
    mj, pb = pair["mujoco"], pair["pybullet"]
    assert (mj["status"] == "ok").all() and (pb["status"] == "ok").all()
    assert spearmanr(mj["speed"], pb["speed"]).statistic >= 0.8
    moving = (np.abs(mj["speed"]) > 0.05) | (np.abs(pb["speed"]) > 0.05)
    assert (np.sign(mj["speed"][moving]) == np.sign(pb["speed"][moving])).all()
    assert np.mean(np.abs(pb["stability"] - mj["stability"])) <= 0.1
    assert np.mean(np.abs(pb["load"] / mj["load"] - 1.0)) <= 0.15
    assert np.mean(mj["fell"] == pb["fell"]) >= 0.9
