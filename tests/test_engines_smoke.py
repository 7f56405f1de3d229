"""Every registered backend: builds, steps, no NaN, finite objectives; standing statics against the hand computation."""

from __future__ import annotations

import dataclasses
from functools import cache

import numpy as np
import pytest

from modgait.problem.evaluator import Evaluation, Evaluator
from modgait.sim.base import backend_names
from tests.conftest import problem

G = 9.81
ROBOTS = {"hexapod": "tripod", "quadruped": "trot"}
SHORT = {"settle_s": 0.3, "ramp_s": 0.3, "max_walk_s": 1.0}


def hand_load(robot) -> float:
    """sum_j |F_j| / W with vertical foot forces: 3 W - g sum_j m_subtree(j), over W.

    Standing, the joint above a subtree carries its leg's ground reaction less the subtree's weight; with
    vertical ground reactions that is GRF_leg - m_subtree g whatever the load distribution between the legs.
    """
    per_leg = len(robot.joint_body) // robot.n_legs
    subtree = sum(robot.subtree_mass_kg(b) for b in robot.joint_body)
    return (per_leg * robot.total_mass_kg - subtree) / robot.total_mass_kg


def hand_load_with_grf(robot, tr) -> float:
    """sum_j |F_j| / W from the measured ground reactions (with their horizontal, friction part), mean over the
    window: joint j of leg i carries F_j = f_i - m_subtree(j) g (f_i: the force of foot i on the terrain)."""
    w = tr.window()
    leg = [j.leg - 1 for j in robot.joints]
    m_sub = np.array([robot.subtree_mass_kg(b) for b in robot.joint_body])
    f = tr.foot_force[w][:, leg, :] - m_sub[None, :, None] * tr.gravity[None, None, :]
    return float(np.linalg.norm(f, axis=-1).sum(-1).mean() / robot.weight_n())


@cache
def standing(engine: str, robot: str) -> tuple[Evaluator, Evaluation]:
    """A 1.5 s standing trial (cached: the agreement tests reuse it)."""
    ev = Evaluator(problem(robot, ROBOTS[robot], engine=engine, sim={"settle_s": 0.3}))
    return ev, ev.stand(1.5)


@pytest.mark.parametrize("engine", backend_names())
def test_backend_builds_steps_and_gives_finite_objectives(engine):
    ev = Evaluator(problem(engine=engine, sim=SHORT))
    assert len(ev.backend.export_model()) > 1000
    res = ev.evaluate(ev.default_x()[None], n_workers=1, keep_traces=True)[0]
    m, tr = res.metrics, res.trace
    assert m.status == "ok", m.message
    assert np.isfinite(m.objectives()).all() and np.isfinite(m.torque_violation)
    assert np.isfinite([m.peak_load, m.max_torque_nm, m.max_connector_force_n, m.max_bending_moment_nm]).all()
    n = ev.schedule(ev.default_x()).n_steps
    assert tr is not None and tr.n_steps == n and tr.walk_start == ev.schedule(ev.default_x()).walk_start
    for f in dataclasses.fields(tr):
        v = getattr(tr, f.name)
        if isinstance(v, np.ndarray) and v.dtype.kind == "f":
            assert np.isfinite(v).all(), f"{engine}: {f.name} has non-finite values"
    nl, nj = ev.robot.n_legs, ev.robot.n_joints
    assert tr.foot_pos.shape == (n, nl, 3) and tr.joint_force.shape == (n, nj, 3) and tr.joint_quat.shape == (n, nj, 4)
    assert np.allclose(np.linalg.norm(tr.joint_quat, axis=-1), 1.0) and np.allclose(tr.gravity, [0, 0, -G])
    assert m.distance_x_m > 0.0 and tr.foot_contact.any()


@pytest.mark.parametrize("engine", backend_names())
def test_backend_batch_consume_in_index_order(engine):
    ev = Evaluator(problem(engine=engine, sim={**SHORT, "max_walk_s": 0.5}))
    rng = np.random.default_rng(3)
    xs = ev.lower + rng.random((3, ev.n_var)) * (ev.upper - ev.lower)
    plans = [ev.plan(x) for x in xs]
    seen: list[int] = []
    out = ev.backend.simulate([p.q_target for p in plans], [p.schedule.walk_start for p in plans], 2,
                              lambda i, tr: (seen.append(i), i, tr.n_steps)[1:])
    assert sorted(seen) == [0, 1, 2]
    assert [o[0] for o in out] == [0, 1, 2] and [o[1] for o in out] == [p.q_target.shape[0] for p in plans]


@pytest.mark.parametrize("robot", list(ROBOTS))
@pytest.mark.parametrize("engine", backend_names())
def test_standing_statics_and_hand_load(engine, robot):
    ev, e = standing(engine, robot)
    tr, rb, m = e.trace, ev.robot, e.metrics
    assert m.status == "ok" and not m.fell, m.message
    assert abs(m.stability - 1.0) < 0.05
    w = tr.window()
    # the vertical components equal the hand statics; the whole magnitude adds the splayed legs' friction
    # (3 % for the presets), and equals the hand value computed with the measured ground reactions
    vertical = np.abs(tr.joint_force_world()[w][..., 2]).sum(-1).mean() / rb.weight_n()
    assert vertical == pytest.approx(hand_load(rb), rel=0.01)
    assert m.load == pytest.approx(hand_load_with_grf(rb, tr), rel=0.01)
    assert m.load > 1.02 * hand_load(rb)
    # the legs carry the base: vertical force through each leg's first joint, summed over legs
    first = [leg.joint_ids[0] for leg in rb.legs]
    fz = -tr.joint_force_world()[w][:, first, 2].sum(axis=1).mean()
    assert fz == pytest.approx(rb.bodies[0].mass_kg * G, rel=0.005)
    # every level of joints carries what is above it
    for level in range(3):
        ids = [leg.joint_ids[level] for leg in rb.legs]
        below = sum(rb.subtree_mass_kg(rb.joint_body[j]) for j in ids)
        carried = -tr.joint_force_world()[w][:, ids, 2].sum(axis=1).mean()
        assert carried == pytest.approx((rb.total_mass_kg - below) * G, rel=0.005)
    # total foot contact normal force equals the weight (foot_force: force of the feet on the terrain)
    assert -tr.foot_force[w][:, :, 2].sum(axis=1).mean() == pytest.approx(rb.weight_n(), rel=0.005)
    assert tr.foot_contact[w].all() and not tr.nonfoot_contact[w].any()
    # the reaction moment about each joint axis is the motor torque (PD torque, unsaturated when standing)
    axial = np.einsum("tjk,jk->tj", tr.joint_moment[w], tr.joint_axis)
    assert np.allclose(axial[-1], tr.tau_demand[w][-1], atol=0.02)
