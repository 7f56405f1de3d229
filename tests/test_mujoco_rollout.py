"""The MuJoCo batch path: segmented rollouts equal one uninterrupted rollout; diverged and stopped gaits end early."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
import pytest
from mujoco import rollout

from modgait.problem.evaluator import Evaluator
from modgait.sim.mujoco_backend import MujocoBackend, _check_divergence
from modgait.sim.trace import Trace
from tests.conftest import problem

FIELDS = ("com", "base_pos", "base_quat", "foot_pos", "foot_contact", "foot_force", "joint_force", "joint_moment",
          "joint_quat", "tau_demand", "q", "qd", "nonfoot_contact")


def _batch(n: int = 5, seed: int = 4) -> tuple[Evaluator, list[np.ndarray], list[int]]:
    """Random hexapod gaits of different lengths (up to 2.5 s of walking)."""
    ev = Evaluator(problem(sim={"max_walk_s": 2.5, "cycles": 1.0, "settle_s": 0.2}))
    rng = np.random.default_rng(seed)
    xs = ev.lower + rng.random((n, ev.n_var)) * (ev.upper - ev.lower)
    xs[:, :6] = rng.uniform(0.05, 0.15, (n, 1))  # strides and swing speeds that give cycles of 0.7 .. 5 s
    xs[:, 6:12] = rng.uniform(0.10, 0.15, (n, 1))
    plans = [ev.plan(x) for x in xs]
    return ev, [p.q_target for p in plans], [p.schedule.walk_start for p in plans]


def _mujoco(ev: Evaluator) -> MujocoBackend:
    be = ev.backend
    assert isinstance(be, MujocoBackend)
    return be


def _uninterrupted(be: MujocoBackend, target: np.ndarray, walk_start: int) -> Trace:
    """One MuJoCo rollout of the whole gait (no segments), read out by the backend."""
    ctrl = be._controls([target], target.shape[0])
    state, sens = rollout.rollout(be.model, [mujoco.MjData(be.model)], be.initial_state[None], ctrl)
    return be._trace(state[0], sens[0], target, target.shape[0], walk_start, copy=True)


@pytest.mark.parametrize("workers", [1, 3])
def test_segments_equal_one_uninterrupted_rollout(workers: int) -> None:
    ev, targets, starts = _batch()
    be = _mujoco(ev)
    assert len({t.shape[0] for t in targets}) > 1 and max(t.shape[0] for t in targets) > 2 * be._segment_steps
    got = be.simulate(targets, starts, workers)
    for tg, ws, tr in zip(targets, starts, got, strict=True):
        ref = _uninterrupted(be, tg, ws)
        assert tr.status == ref.status == "ok" and tr.n_steps == tg.shape[0]
        for f in FIELDS:
            assert np.array_equal(getattr(tr, f), getattr(ref, f)), f


def test_consume_gets_every_gait_once_in_any_order() -> None:
    ev, targets, starts = _batch(7, seed=9)
    seen: list[int] = []

    def consume(i: int, tr: Trace) -> Any:
        seen.append(i)
        return float(tr.joint_force.sum())

    out = ev.backend.simulate(targets, starts, 2, consume)
    assert sorted(seen) == list(range(7))
    assert out == [float(t.joint_force.sum()) for t in ev.backend.simulate(targets, starts, 1)]


def test_diverging_gait_stops_after_its_first_segment(monkeypatch: pytest.MonkeyPatch) -> None:
    ev, targets, starts = _batch(2)
    be = _mujoco(ev)
    be.model.opt.timestep = 0.05  # 12x the control period: the servos blow up within the first second
    calls: list[int] = []
    segment = MujocoBackend._segment

    def counted(self: MujocoBackend, r: Any, e: Any) -> None:
        calls.append(r.index)
        segment(self, r, e)

    monkeypatch.setattr(MujocoBackend, "_segment", counted)
    got = be.simulate(targets, starts, 2)
    assert [tr.status for tr in got] == ["diverged", "diverged"]
    assert all("jumped" in tr.message for tr in got) and all("mjWARN_BADQACC" in tr.warnings for tr in got)
    assert calls.count(0) == calls.count(1) == 1  # one segment each, not the whole gait


def test_a_stopped_rollout_fails_only_its_own_gait() -> None:
    ev, targets, starts = _batch(3)
    bad = targets[1].copy()
    bad[100:, 0] = np.nan  # MuJoCo refuses the control and stops this rollout
    got = ev.backend.simulate([targets[0], bad, targets[2]], starts, 2)
    assert got[1].status == "error" and "mjWARN_BADCTRL" in got[1].message and got[1].warnings
    for i in (0, 2):  # the others are untouched and carry no warning of the bad gait
        ref = _uninterrupted(_mujoco(ev), targets[i], starts[i])
        assert got[i].status == "ok" and not got[i].warnings
        assert np.array_equal(got[i].joint_force, ref.joint_force)


def test_an_error_on_an_engine_thread_reaches_the_caller(monkeypatch: pytest.MonkeyPatch) -> None:
    """An unexpected exception in an engine thread's segment check is raised by simulate (no hang, no lost gait)."""
    ev, targets, starts = _batch(3)

    def broken(self: MujocoBackend, r: Any) -> bool:
        raise RuntimeError("check failed")

    monkeypatch.setattr(MujocoBackend, "_continues", broken)
    with pytest.raises(RuntimeError, match="check failed"):
        _mujoco(ev).simulate(targets, starts, 2)


def test_readout_skips_only_what_the_segment_checks_passed() -> None:
    """With the first `checked` control steps known finite and without a jump, the readout's divergence check gives
    the verdict and message of checking every step, for jumps and non-finite values anywhere after them."""
    rng = np.random.default_rng(2)
    qadr = np.arange(7, 25)
    n_checked = 0
    for _ in range(3000):
        t = int(rng.integers(1, 40))
        qpos = np.cumsum(rng.normal(scale=0.03, size=(t, 25)), axis=0)
        qvel = rng.normal(size=(t, 24))
        checked = int(rng.integers(0, t + 1))
        k = int(rng.integers(max(0, checked - 1), t))
        kind = int(rng.integers(0, 4))
        if kind == 1:
            qpos[k:, int(rng.integers(7, 25))] += rng.uniform(0.3, 2.0)  # a jump (beyond 0.5 rad or not)
        elif kind == 2:
            qpos[k, 9] = np.nan
        elif kind == 3:
            qvel[k, 3] = np.inf
        if np.abs(np.diff(qpos[:checked, qadr], axis=0)).max(initial=0.0) > 0.5:
            continue  # the segment checks would have stopped this gait
        q0 = qpos[:1, qadr] + rng.normal(scale=float(rng.choice([0.01, 1.0])), size=(1, 18))
        full, part = Trace.__new__(Trace), Trace.__new__(Trace)
        for tr in (full, part):
            tr.q, tr.status, tr.message = q0, "ok", ""
        _check_divergence(full, qpos, qvel, qadr)
        _check_divergence(part, qpos, qvel, qadr, checked)
        assert (part.status, part.message) == (full.status, full.message)
        n_checked += full.status != "ok"
    assert n_checked > 500
