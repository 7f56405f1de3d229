"""The periodic gait (docs/objectives.md): cycle period, leg phases, stance/swing, foot paths over a cycle."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from modgait.gait.params import GaitParams
from modgait.gait.patterns import Pattern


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
    """psi_i(t) = frac(t / T - phi_i), shape (T, n_legs): 0 at leg i's touch-down (phi_i: its touch-down phase)."""
    return np.mod(t[:, None] / period_s - phases[None, :], 1.0)


def in_swing(psi: NDArray[np.float64], swing_frac: NDArray[np.float64]) -> NDArray[np.bool_]:
    """True where a leg swings: the last swing_frac of its cycle (it lifts off at psi = 1 - swing_frac)."""
    return psi >= 1.0 - swing_frac[None, :]


def swing_profile(u: NDArray[np.float64], lift_m: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Swing progress u in [0, 1] -> (share of the stride covered, lift): cycloid and (1 - cos) / 2 * H.

    Both have zero velocity at lift-off (u = 0) and touch-down (u = 1); the lift peaks at H at mid-swing.
    """
    return u - np.sin(2 * np.pi * u) / (2 * np.pi), lift_m * (1.0 - np.cos(2 * np.pi * u)) / 2


def foot_offsets(
    t: NDArray[np.float64], p: GaitParams, pattern: Pattern
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Foot displacement (T, n_legs, 3) from the nominal standing foot, in the base frame; swing mask.

    Stance: the foot moves backward (-x) by L_i at constant speed, from +L_i/2 at touch-down (psi = 0).
    Swing: forward from -L_i/2 with the swing profile (cycloid, lift H).
    """
    tm = timing(p)
    psi = leg_phase(t, tm.period_s, np.asarray(pattern.phases))
    s = tm.swing_frac[None, :]
    L = p.stride_m[None, :]
    swing = in_swing(psi, tm.swing_frac)
    off = np.zeros(psi.shape + (3,))
    off[..., 0] = L / 2 - L * psi / (1.0 - s)  # stance
    # the swing profile only where a leg swings (its sin and cos are most of the cost; same values per sample)
    at, leg = np.nonzero(swing)
    s_sw, L_sw = tm.swing_frac[leg], p.stride_m[leg]
    u = np.clip((psi[at, leg] - (1.0 - s_sw)) / s_sw, 0.0, 1.0)
    share, swing_z = swing_profile(u, p.swing_height_m)
    off[at, leg, 0] = -L_sw / 2 + L_sw * share
    off[at, leg, 2] = swing_z
    return off, swing
