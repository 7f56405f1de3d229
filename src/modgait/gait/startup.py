"""Start-up: from the standing pose into the gait by lifted steps, one phase group at a time (no foot dragged).

The gait's first foot positions differ from the standing ones by up to L_i / 2. Instead of sliding the loaded
feet there, the start-up steps each phase group (the legs that swing together in the gait) in turn from its
standing position to where the gait takes it over, with the gait's own swing profile (cycloid forward, lift
(1 - cos) / 2 * H), while every other foot stands still and the body stays where it is. A step lasts the
leg's swing time t_sw,i = L_i / V_i, capped at ``step_max_s`` so that slow gaits do not spend minutes
starting. After the last step the feet hold for ``hold_s`` (the body settles), then the gait begins at phase 0.

A leg that is in the air at gait phase 0 (a custom phase table can place a swing across t = 0) steps to its
lift-off point instead and starts its first gait swing early, at its lift-off time (a negative gait time),
while the others still stand: the start-up then ends with that swing's lead-in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from modgait.gait.cycle import foot_offsets, swing_profile, timing
from modgait.gait.params import GaitParams
from modgait.gait.patterns import Pattern

STEP_EPS_M = 1e-4  # a foot closer than this to its target does not step


@dataclass(frozen=True)
class Startup:
    """Layout of one start-up; times in seconds from its beginning unless named gait time."""

    lift_s: NDArray[np.float64]  # (n_legs,) when each leg's step begins (NaN: the leg does not step)
    step_s: NDArray[np.float64]  # (n_legs,) how long each step lasts
    target: NDArray[np.float64]  # (n_legs, 3) foot offset each leg stands on after its step (on the ground)
    entry_s: NDArray[np.float64]  # (n_legs,) gait time (<= 0) from which each leg follows the gait
    lift_m: float  # height of the steps (the gait's H)
    steps_s: float  # when the last step has landed
    hold_s: float  # standing still after the steps
    duration_s: float  # steps_s + hold_s + the lead-in of a swing across gait time 0

    def offsets(self, u: NDArray[np.float64], gait_off: NDArray[np.float64]) -> NDArray[np.float64]:
        """Foot offsets (len(u), n_legs, 3) at start-up times u; `gait_off`: the gait's offsets at u - duration_s."""
        u = np.asarray(u, dtype=float)[:, None]
        lift = np.where(np.isnan(self.lift_s), -np.inf, self.lift_s)[None, :]
        v = np.clip((u - lift) / self.step_s[None, :], 0.0, 1.0)
        v = np.where(np.isinf(lift), 1.0, v)  # a leg that does not step stands on its target from the start
        sx, sz = swing_profile(v, self.lift_m)
        off = self.target[None, :, :] * sx[..., None]
        off[..., 2] += sz
        follow = (u - self.duration_s) >= self.entry_s[None, :]
        return np.where(follow[..., None], gait_off, off)


def plan_startup(p: GaitParams, pattern: Pattern, hold_s: float, step_max_s: float) -> Startup:
    """The start-up of gait p: which legs step when, where to, and how long it all takes."""
    tm = timing(p)
    phases = np.asarray(pattern.phases, dtype=float)
    psi0 = np.mod(-phases, 1.0)
    airborne = psi0 > 1.0 - tm.swing_frac + 1e-12  # in swing at gait phase 0: enter at the lift-off instead
    entry = np.where(airborne, -(psi0 - (1.0 - tm.swing_frac)) * tm.period_s, 0.0)
    n = p.n_legs
    target = np.array([foot_offsets(np.array([entry[i]]), p, pattern)[0][0, i] for i in range(n)])
    step = np.minimum(tm.swing_s, step_max_s)
    moves = np.linalg.norm(target, axis=1) > STEP_EPS_M
    lift = np.full(n, np.nan)
    clock = 0.0
    for ph in sorted({round(float(v), 9) for v in phases}):
        group = moves & (np.abs(phases - ph) < 1e-9)
        if group.any():
            lift[group] = clock
            clock += float(step[group].max())
    lead = float(-entry.min())
    return Startup(lift, step, target, entry, float(p.swing_height_m), clock, float(hold_s), clock + hold_s + lead)
