"""Continuous-time joint targets of a gait: where settle, ramp and walking lie in time, and q*(t) at any t."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from modgait.gait.generator import Schedule, foot_offsets
from modgait.gait.ik import robot_ik, standing_pose
from modgait.gait.params import GaitParams
from modgait.gait.patterns import Pattern
from modgait.robot.multibody import MultiBody


@dataclass(frozen=True)
class Timeline:
    """Where the phases of an evaluation lie in time (s), on the control grid of the evaluation."""

    settle_s: float  # standing pose until here
    walk_start_s: float  # ramp from settle_s to here, then the gait (its phase 0 at walk_start_s)
    eval_walk_s: float  # walking window over which the objectives were computed

    @classmethod
    def of(cls, sched: Schedule) -> Timeline:
        """The timeline of an evaluation schedule (rounded to its control steps, as plan_joints does)."""
        n_settle = int(round(sched.settle_s / sched.dt))
        return cls(n_settle * sched.dt, sched.walk_start * sched.dt, (sched.n_steps - sched.walk_start) * sched.dt)


def targets_at(robot: MultiBody, pattern: Pattern, p: GaitParams, t: NDArray[np.float64],
               tl: Timeline) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Joint targets (len(t), n_joints) at arbitrary times and the clamp mask (len(t), n_legs).

    The continuous-time form of ``generator.plan_joints``: standing pose before ``settle_s``, a smoothstep
    blend from the standing feet into the gait's first foot positions until ``walk_start_s``, then the gait.
    """
    t = np.asarray(t, dtype=float)
    stand_feet = np.array([leg.stand_foot_base for leg in robot.legs])
    ramp = tl.walk_start_s - tl.settle_s
    first, _ = foot_offsets(np.zeros(1), p, pattern)
    walk = t >= tl.walk_start_s
    off, _ = foot_offsets(np.where(walk, t - tl.walk_start_s, 0.0), p, pattern)
    w = np.clip((t - tl.settle_s) / ramp, 0.0, 1.0) if ramp > 0 else np.ones_like(t)
    w = (3 * w**2 - 2 * w**3)[:, None, None]
    feet = np.where(walk[:, None, None], stand_feet[None] + off, stand_feet[None] + w * first)
    stand = standing_pose(robot)
    q, clamped, _ = robot_ik(robot, feet, stand)
    settle = t < tl.settle_s
    q[settle] = stand
    clamped[settle] = False
    return q, clamped
