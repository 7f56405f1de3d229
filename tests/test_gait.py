"""Gait generator: phase tables, timing, foot paths and IK round trips (no engine)."""

import numpy as np
import pytest

from modgait.core.errors import UserError
from modgait.gait.cycle import foot_offsets, in_swing, leg_phase, timing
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


@pytest.mark.parametrize("name", ["hexapod", "quadruped"])
def test_all_legs_at_once_equal_each_leg_alone(name):
    """robot_ik solves every analytic leg in one expression; each leg's angles, clamp flags and errors are those of
    leg_ik and leg_fk on that leg alone, to the bit, for reachable and unreachable targets."""
    robot = build_robot(name)
    rng = np.random.default_rng(5)
    feet = np.array([leg.stand_foot_base for leg in robot.legs])[None] + rng.uniform(
        [-0.15, -0.15, -0.05], [0.15, 0.15, 0.45], size=(400, robot.n_legs, 3))
    feet[::9] += rng.normal(scale=1.0, size=(len(feet[::9]), robot.n_legs, 3))  # far out of reach
    q, clamped, error = robot_ik(robot, feet)
    assert clamped.any() and not clamped.all()
    for i, leg in enumerate(robot.legs):
        ranges = np.array([robot.joints[j].range_rad for j in leg.joint_ids])
        target = base_to_leg(leg, feet[:, i])
        qi, ci = leg_ik(leg, target, ranges)
        np.testing.assert_array_equal(q[:, list(leg.joint_ids)], qi)
        np.testing.assert_array_equal(clamped[:, i], ci)
        np.testing.assert_array_equal(error[:, i], np.linalg.norm(leg_fk(leg, qi) - target, axis=-1))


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


def _schedule(pattern_name: str, x: np.ndarray, cycles: float = 2.0, max_walk_s: float = 20.0):
    from modgait.gait.generator import make_schedule

    pat = PATTERNS[pattern_name]
    return make_schedule(decode(x, pat.n_legs), pat, 1 / 240, cycles, max_walk_s, 0.5, 0.5, 2.0)


def test_window_is_whole_cycles():
    from modgait.gait.generator import window_cycles

    assert window_cycles(14.8, 2.0, 20.0) == 1 and window_cycles(4.0, 2.0, 20.0) == 2
    assert window_cycles(25.0, 2.0, 20.0) == 0 and window_cycles(10.0, 8.0, 20.0) == 2
    assert window_cycles(5.0, 2.0, 10.0) == 2  # exactly fitting cycles fit
    pat = PATTERNS["trot"]
    x = parse_params(4, np.zeros(10), "L=0.2,V=0.03,H=0.2,beta=0.55")
    s = _schedule("trot", x)
    t = timing(decode(x, 4)).period_s
    assert s.cycles == 1 and s.walk_s == pytest.approx(t) and abs(s.n_walk * s.dt - t) <= s.dt / 2
    assert s.n_steps == s.walk_start + s.n_walk + 1  # the closing sample
    slow = _schedule("trot", parse_params(4, np.zeros(10), "L=0.3,V=0.01,H=0.2,beta=0.55"))
    assert slow.cycles == 0 and slow.walk_s == 20.0  # not one cycle fits: part of one (infeasible)
    assert pat.n_legs == 4


@pytest.mark.parametrize("name", ["trot", "tripod", "tetrapod", "wave"])
def test_start_up_moves_no_foot_on_the_ground(name):
    """Planned foot paths of the start-up: a foot on the ground (no lift) stays where it is; every leg reaches
    its gait position, and the plan joins the gait continuously at walk_start."""
    from modgait.gait.cycle import foot_offsets
    from modgait.gait.timeline import targets_at

    pat = PATTERNS[name]
    robot = build_robot("quadruped" if pat.n_legs == 4 else "hexapod")
    lo, hi = vector_bounds(GaitBounds(), pat)
    rng = np.random.default_rng(5)
    for _ in range(3):
        x = lo + rng.random(lo.size) * (hi - lo)
        p = decode(x, pat.n_legs)
        sched = _schedule(name, x)
        tl = sched.timeline()
        t = np.arange(sched.n_settle, sched.walk_start + 1) * sched.dt
        gait, _ = foot_offsets(t - tl.walk_start_s, p, pat)
        off = tl.startup.offsets(t - tl.startup_start_s, gait)
        grounded = off[..., 2] <= 1e-12
        for leg in range(pat.n_legs):
            g = grounded[:, leg]
            moved = np.linalg.norm(np.diff(off[:, leg, :2], axis=0), axis=-1)
            assert moved[g[1:] & g[:-1]].max(initial=0.0) < 1e-12, (name, leg)
        first, _ = foot_offsets(np.zeros(1), p, pat)
        assert np.abs(off[-1] - first[0]).max() < 1e-9  # at walk_start the feet are where the gait has them
        assert (~grounded).any(axis=0).all()  # every leg stepped (lifted)
        q, _, _ = targets_at(robot, pat, p, np.arange(sched.n_steps) * sched.dt, tl)
        for k in (sched.n_settle, sched.walk_start):  # the targets join the standing pose and the gait
            assert np.abs(q[k] - q[k - 1]).max() < 0.01, (name, k)
