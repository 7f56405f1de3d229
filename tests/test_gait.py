"""Gait generator: phase tables, timing, foot paths and IK round trips (no engine)."""

import numpy as np
import pytest

from modgait.core.errors import UserError
from modgait.gait.generator import foot_offsets, in_swing, leg_phase, timing
from modgait.gait.ik import base_to_leg, leg_fk, leg_ik, robot_ik, standing_pose
from modgait.gait.params import GaitBounds, decode, duty_bounds, parse_params, vector_bounds
from modgait.gait.patterns import PATTERNS, get_pattern
from modgait.robot.assembly import build_robot

PROMISE = {"trot": 2, "tripod": 3, "tetrapod": 4, "wave": 5}


def _stance_count(pattern, x):
    p = decode(x, pattern.n_legs)
    tm = timing(p)
    t = np.linspace(0, tm.period_s, 20001)
    swing = in_swing(leg_phase(t, tm.period_s, np.array(pattern.phases)), tm.swing_frac)
    return (~swing).sum(axis=1)


@pytest.mark.parametrize("name", list(PATTERNS))
@pytest.mark.parametrize("end", [0, 1])
def test_min_legs_in_stance_at_duty_bounds(name, end):
    pat = PATTERNS[name]
    lo, hi = vector_bounds(GaitBounds(), pat)
    rng = np.random.default_rng(1)
    for _ in range(5):  # random strides/speeds, duty at the bound of its range
        x = lo + rng.random(lo.size) * (hi - lo)
        x[-1] = (lo if end == 0 else hi)[-1]
        assert _stance_count(pat, x).min() >= PROMISE[name]


def test_phase_tables_match_design():
    assert PATTERNS["trot"].phases == (0.0, 0.5, 0.5, 0.0)  # {1,4} and {2,3}
    assert PATTERNS["tripod"].phases == (0.0, 0.5, 0.5, 0.0, 0.0, 0.5)  # {1,4,5} and {2,3,6}
    assert sorted(set(np.round(PATTERNS["tetrapod"].phases, 6))) == [0.0, 0.333333, 0.666667]
    wave = np.array(PATTERNS["wave"].phases)
    order = np.argsort(wave) + 1
    assert list(order) == [5, 3, 1, 6, 4, 2]  # rear to front, left side then right side
    assert np.allclose(np.diff(np.sort(wave)), 1 / 6)


def test_timing_definition():
    p = decode(np.r_[[0.2, 0.1, 0.2, 0.2], [0.1, 0.1, 0.05, 0.1], 0.2, 0.6], 4)
    tm = timing(p)
    assert tm.swing_s.tolist() == pytest.approx([2.0, 1.0, 4.0, 2.0])
    assert tm.period_s == pytest.approx(4.0 / 0.4)
    assert tm.swing_frac.max() == pytest.approx(0.4)


def test_foot_path_stance_back_swing_forward_with_peak_height():
    pat = PATTERNS["trot"]
    p = decode(np.r_[[0.2] * 4, [0.1] * 4, 0.15, 0.6], 4)
    tm = timing(p)
    t = np.linspace(0, tm.period_s, 4001)
    off, swing = foot_offsets(t, p, pat)
    x0 = off[:, 0, 0]
    st = ~swing[:, 0]
    assert np.all(np.diff(x0[st][: st.sum() // 2]) <= 1e-12)  # stance moves backward
    assert off[:, 0, 2].max() == pytest.approx(0.15, abs=1e-4)
    assert np.all(off[st, 0, 2] == 0.0)
    assert x0.max() == pytest.approx(0.1, abs=1e-3) and x0.min() == pytest.approx(-0.1, abs=1e-3)


def test_ik_round_trip_within_1mm_and_unreachable_counted():
    robot = build_robot("hexapod")
    rng = np.random.default_rng(3)
    for leg in robot.legs:
        ranges = np.array([robot.joints[j].range_rad for j in leg.joint_ids])
        stand = base_to_leg(leg, np.array(leg.stand_foot_base))
        targets = stand + rng.uniform([-0.08, -0.08, -0.02], [0.08, 0.08, 0.4], size=(500, 3))
        q, clamped = leg_ik(leg, targets, ranges)
        err = np.linalg.norm(leg_fk(leg, q) - targets, axis=1)
        assert err[~clamped].max() < 1e-3
        far = stand + np.array([[2.0, 0.0, 0.0], [0.0, 0.0, 3.0]])
        qf, cf = leg_ik(leg, far, ranges)
        assert cf.all()
        assert np.all(qf >= ranges[:, 0] - 1e-12) and np.all(qf <= ranges[:, 1] + 1e-12)
    feet = np.array([leg.stand_foot_base for leg in robot.legs])[None].repeat(3, axis=0)
    feet[1, 0, 0] += 5.0
    _, clamped, error = robot_ik(robot, feet)
    assert clamped.sum() == 1
    assert error[1, 0] > 4.0 and error[~clamped].max() < 1e-9  # how far the clamped foot stays from its target


def test_standing_pose_reaches_nominal_feet():
    robot = build_robot("quadruped")
    q = standing_pose(robot)
    for leg in robot.legs:
        p = leg_fk(leg, q[list(leg.joint_ids)])
        np.testing.assert_allclose(p, base_to_leg(leg, np.array(leg.stand_foot_base)), atol=1e-9)


def test_pattern_errors():
    with pytest.raises(UserError, match="4-leg gait"):
        get_pattern("trot", 6)
    with pytest.raises(UserError, match="unknown gait"):
        get_pattern("gallop", 4)
    with pytest.raises(UserError, match="phases"):
        get_pattern("custom", 8, (0.0, 0.5))
    with pytest.raises(UserError, match="bounds.duty"):
        duty_bounds(GaitBounds(duty=(0.4, 0.7)), PATTERNS["tripod"])
    custom = get_pattern("custom", 8, (0.0, 0.5) * 4)
    assert custom.min_duty() == pytest.approx(0.5)


def test_parse_params_scalars_lists_and_errors(tmp_path):
    base = np.zeros(10)
    x = parse_params(4, base, "L=0.2,V=0.1,H=0.15,beta=0.6,L3=0.1")
    assert x.tolist() == [0.2, 0.2, 0.1, 0.2, 0.1, 0.1, 0.1, 0.1, 0.15, 0.6]
    f = tmp_path / "p.json"
    f.write_text('{"L": [0.1, 0.2, 0.3, 0.1], "duty": 0.55}')
    assert parse_params(4, base, None, f)[:4].tolist() == [0.1, 0.2, 0.3, 0.1]
    f.write_text("{not json")
    with pytest.raises(UserError, match="not valid JSON"):
        parse_params(4, base, None, f)
    with pytest.raises(UserError, match="unknown variable"):
        parse_params(4, base, "Q=1")
