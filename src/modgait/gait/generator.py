"""Gait timing and foot paths (docs/design.md): phase, stance/swing, smooth swing profile, joint targets."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from modgait.gait.ik import ik_error_p99, robot_ik, standing_pose
from modgait.gait.params import GaitParams
from modgait.gait.patterns import Pattern
from modgait.robot.multibody import MultiBody


@dataclass(frozen=True)
class Timing:
    """Cycle period and per-leg swing durations of one gait."""

    period_s: float  # T = max_i t_sw,i / (1 - beta)
    swing_s: NDArray[np.float64]  # t_sw,i = L_i / V_i
    swing_frac: NDArray[np.float64]  # t_sw,i / T


def timing(p: GaitParams) -> Timing:
    """The common cycle period and per-leg swing times."""
    t_sw = p.stride_m / p.swing_speed_m_s
    period = float(t_sw.max() / (1.0 - p.duty))
    return Timing(period, t_sw, t_sw / period)


def leg_phase(t: NDArray[np.float64], period_s: float, phases: NDArray[np.float64]) -> NDArray[np.float64]:
    """psi_i(t) = frac(t / T - phi_i), shape (T, n_legs)."""
    return np.mod(t[:, None] / period_s - phases[None, :], 1.0)


def in_swing(psi: NDArray[np.float64], swing_frac: NDArray[np.float64]) -> NDArray[np.bool_]:
    """True where a leg swings: the last swing_frac of its cycle."""
    return psi >= 1.0 - swing_frac[None, :]


def foot_offsets(
    t: NDArray[np.float64], p: GaitParams, pattern: Pattern
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Foot displacement (T, n_legs, 3) from the nominal standing foot, in the base frame; swing mask.

    Stance: the foot moves backward (-x) by L_i at constant speed. Swing: forward with a cycloid profile and
    a lift (1 - cos) / 2 * H, both with zero velocity at lift-off and touch-down.
    """
    tm = timing(p)
    psi = leg_phase(t, tm.period_s, np.asarray(pattern.phases))
    s = tm.swing_frac[None, :]
    L = p.stride_m[None, :]
    swing = in_swing(psi, tm.swing_frac)
    u = np.clip((psi - (1.0 - s)) / s, 0.0, 1.0)
    stance_x = L / 2 - L * psi / (1.0 - s)
    swing_x = -L / 2 + L * (u - np.sin(2 * np.pi * u) / (2 * np.pi))
    swing_z = p.swing_height_m * (1.0 - np.cos(2 * np.pi * u)) / 2
    off = np.zeros(psi.shape + (3,))
    off[..., 0] = np.where(swing, swing_x, stance_x)
    off[..., 2] = np.where(swing, swing_z, 0.0)
    return off, swing


@dataclass(frozen=True)
class Schedule:
    """Time layout of one evaluation: standing settle, ramp into the gait, then the walking window."""

    dt: float
    settle_s: float
    ramp_s: float
    walk_s: float

    @property
    def n_steps(self) -> int:
        """Control steps in the whole evaluation."""
        return int(round((self.settle_s + self.ramp_s + self.walk_s) / self.dt))

    @property
    def walk_start(self) -> int:
        """Index of the first control step of the walking window."""
        return int(round((self.settle_s + self.ramp_s) / self.dt))


def make_schedule(p: GaitParams, dt: float, cycles: float, max_walk_s: float, settle_s: float,
                  ramp_s: float) -> Schedule:
    """Walk for `cycles` gait cycles, capped at `max_walk_s`."""
    walk = min(cycles * timing(p).period_s, max_walk_s)
    return Schedule(dt, settle_s, ramp_s, walk)


@dataclass(frozen=True)
class JointPlan:
    """Joint targets for a whole evaluation and what the planner noticed."""

    q_target: NDArray[np.float64]  # (n_steps, n_joints), rad
    swing: NDArray[np.bool_]  # (n_walk, n_legs) planned swing mask in the walking window
    clamped: int  # number of (step, leg) targets clamped to the workspace
    schedule: Schedule
    timing: Timing
    ik_error_m: float = 0.0  # p99 distance between planned and reachable foot positions (m)


def plan_joints(robot: MultiBody, pattern: Pattern, p: GaitParams, sched: Schedule,
                q_stand: NDArray[np.float64] | None = None) -> JointPlan:
    """Joint targets: stand, blend into the gait's first foot positions, then walk."""
    n_settle = int(round(sched.settle_s / sched.dt))
    n_ramp = sched.walk_start - n_settle
    n_walk = sched.n_steps - sched.walk_start
    t_walk = np.arange(n_walk, dtype=np.float64) * sched.dt
    off, swing = foot_offsets(t_walk, p, pattern)
    stand_feet = np.array([leg.stand_foot_base for leg in robot.legs])
    first, _ = foot_offsets(np.zeros(1), p, pattern)
    w = np.arange(n_ramp) / max(n_ramp, 1)
    w = (3 * w**2 - 2 * w**3)[:, None, None]  # smoothstep blend
    feet = np.concatenate([
        np.broadcast_to(stand_feet, (n_settle,) + stand_feet.shape),
        stand_feet[None] + w * first,
        stand_feet[None] + off,
    ])
    stand = standing_pose(robot) if q_stand is None else q_stand
    q, clamped, error = robot_ik(robot, feet, stand)
    q[:n_settle] = stand
    return JointPlan(q, swing, int(clamped.sum()), sched, timing(p), ik_error_p99(error))
