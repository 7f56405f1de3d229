"""Inverse kinematics of a robot's legs: closed form for yaw-pitch-pitch legs, numerical for every other chain.

The analytic solver (leg_ik) is the fast path for twister-pivot-pivot legs; any other chain goes through the damped
least-squares solver of gait/chain_ik.py, warm-started along time from the standing pose, which is also its posture
reference. A target a leg cannot reach is followed by its closest reachable point and counted as clamped; the
distance between planned and reached foot is returned for every target (a record's ik_error_m is its p99).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from modgait.core.errors import UserError
from modgait.gait.chain_ik import chain_groups, joint_heights, solve_points, solve_series
from modgait.robot.multibody import LegKinematics, MultiBody

_EPS = 1e-4
REACH_TOL_M = 1e-4  # a numerically solved target counts as reached (not clamped) within this distance


def base_to_leg(leg: LegKinematics, p_base: NDArray[np.float64]) -> NDArray[np.float64]:
    """Foot positions (..., 3) in the base frame to the leg frame (origin on the yaw axis, x outward)."""
    c, s = np.cos(leg.mount_yaw_rad), np.sin(leg.mount_yaw_rad)
    d = p_base - np.asarray(leg.mount_pos)
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1], d[..., 2]], axis=-1)


def leg_to_base(leg: LegKinematics, p_leg: NDArray[np.float64]) -> NDArray[np.float64]:
    """Inverse of base_to_leg."""
    c, s = np.cos(leg.mount_yaw_rad), np.sin(leg.mount_yaw_rad)
    x = c * p_leg[..., 0] - s * p_leg[..., 1] + leg.mount_pos[0]
    y = s * p_leg[..., 0] + c * p_leg[..., 1] + leg.mount_pos[1]
    return np.stack([x, y, p_leg[..., 2] + leg.mount_pos[2]], axis=-1)


def leg_fk(leg: LegKinematics, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Foot centre in the leg frame for joint angles q (..., 3) = (yaw, hip, knee); positive pitch lifts."""
    yaw, a1, a2 = q[..., 0], q[..., 1], q[..., 2]
    rho = leg.coxa_m + leg.femur_m * np.cos(a1) + leg.tibia_m * np.cos(a1 + a2)
    z = leg.femur_m * np.sin(a1) + leg.tibia_m * np.sin(a1 + a2)
    return np.stack([rho * np.cos(yaw), rho * np.sin(yaw), z], axis=-1)


def leg_ik(
    leg: LegKinematics, p_leg: NDArray[np.float64], ranges: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Joint angles (..., 3) reaching foot positions (..., 3) in the leg frame, knee above the foot.

    Unreachable targets (outside the femur/tibia annulus or the joint ranges `ranges` (3, 2)) are clamped
    to the workspace; the returned mask marks them.
    """
    x, y, z = p_leg[..., 0], p_leg[..., 1], p_leg[..., 2]
    yaw = np.arctan2(y, x)
    rho = np.hypot(x, y) - leg.coxa_m
    lf, lt = leg.femur_m, leg.tibia_m
    d = np.hypot(rho, z)
    dmin, dmax = abs(lf - lt) + _EPS, lf + lt - _EPS
    dc = np.clip(d, dmin, dmax)
    clamped = (d < dmin) | (d > dmax)
    scale = np.where(d > 0, dc / np.maximum(d, 1e-12), 1.0)
    rho, z = rho * scale, z * scale
    cos2 = np.clip((dc**2 - lf**2 - lt**2) / (2 * lf * lt), -1.0, 1.0)
    a2 = -np.arccos(cos2)
    a1 = np.arctan2(z, rho) - np.arctan2(lt * np.sin(a2), lf + lt * np.cos(a2))
    q = np.stack([yaw, a1, a2], axis=-1)
    lo, hi = ranges[:, 0], ranges[:, 1]
    out = (q < lo) | (q > hi)
    clamped = clamped | out.any(axis=-1)
    return np.clip(q, lo, hi), clamped


class IKSolution(NamedTuple):
    """Joint targets q (T, n_joints) for foot targets; clamped (T, n_legs); error_m (T, n_legs): |planned - reached|."""

    q: NDArray[np.float64]
    clamped: NDArray[np.bool_]
    error_m: NDArray[np.float64]


def _numeric_legs(robot: MultiBody) -> list[int]:
    return [i for i, leg in enumerate(robot.legs) if not leg.analytic]


def robot_ik(robot: MultiBody, feet_base: NDArray[np.float64],
             q_stand: NDArray[np.float64] | None = None) -> IKSolution:
    """Joint targets (T, n_joints) for foot centres (T, n_legs, 3) in the base frame, in time order.

    Numerical legs start from, and are held near, the standing pose `q_stand` (computed when not given).
    """
    t = feet_base.shape[0]
    q = np.zeros((t, robot.n_joints))
    clamped = np.zeros((t, robot.n_legs), dtype=bool)
    error = np.zeros((t, robot.n_legs))
    for i, leg in enumerate(robot.legs):  # loop over legs (few), vectorised over time
        if not leg.analytic:
            continue
        ranges = np.array([robot.joints[j].range_rad for j in leg.joint_ids])
        target = base_to_leg(leg, feet_base[:, i, :])
        qi, ci = leg_ik(leg, target, ranges)
        q[:, list(leg.joint_ids)] = qi
        clamped[:, i] = ci
        error[:, i] = np.linalg.norm(leg_fk(leg, qi) - target, axis=-1)
    numeric = _numeric_legs(robot)
    if numeric:
        stand = standing_pose(robot) if q_stand is None else np.asarray(q_stand, dtype=float)
        for g in chain_groups(robot, numeric):
            target = np.stack([base_to_leg(robot.legs[i], feet_base[:, i, :]) for i in g.legs], axis=1)
            q0 = stand[g.joint_ids]
            qg, eg = solve_series(g, target, q0, q0)
            for k, i in enumerate(g.legs):
                q[:, list(robot.legs[i].joint_ids)] = qg[:, k]
                error[:, i] = eg[:, k]
                clamped[:, i] = eg[:, k] > REACH_TOL_M
    return IKSolution(q, clamped, error)


def ik_error_p99(error_m: NDArray[np.float64]) -> float:
    """The record's ik_error_m: 99th percentile of the planned-vs-reached foot distance over every (step, leg)."""
    return float(np.percentile(error_m, 99.0)) if error_m.size else 0.0


def standing_pose(robot: MultiBody) -> NDArray[np.float64]:
    """Joint angles (n_joints,) of the nominal standing posture: every foot at the stance's reach and height.

    A numerical leg takes, of the solutions found from its seeds that reach the foot position, the one whose
    joints stand highest above its foot (knees up). UserError naming the first leg that cannot stand so.
    """
    feet = np.array([leg.stand_foot_base for leg in robot.legs])[None]
    q = np.zeros(robot.n_joints)
    miss = np.zeros(robot.n_legs)
    clamped = np.zeros(robot.n_legs, dtype=bool)
    for i, leg in enumerate(robot.legs):
        if leg.analytic:
            ranges = np.array([robot.joints[j].range_rad for j in leg.joint_ids])
            target = base_to_leg(leg, feet[:, i, :])
            qi, ci = leg_ik(leg, target, ranges)
            q[list(leg.joint_ids)] = qi[0]
            clamped[i] = bool(ci[0])
            miss[i] = float(np.linalg.norm(leg_fk(leg, qi) - target))
    for g in chain_groups(robot, _numeric_legs(robot)):
        target = np.stack([base_to_leg(robot.legs[i], feet[:, i, :]) for i in g.legs], axis=1)
        qs, es = solve_points(g, target)  # (S, 1, L, J), (S, 1, L)
        heights = joint_heights(g, qs[:, 0])  # (S, L, J)
        clearance = heights[..., :-1].min(axis=-1) - heights[..., -1] if g.n_joints > 1 else \
            -np.abs(qs[:, 0]).sum(axis=-1)
        err = es[:, 0]
        score = np.where(err <= REACH_TOL_M, clearance, -np.inf)
        for k, i in enumerate(g.legs):
            best = int(np.argmax(score[:, k])) if np.isfinite(score[:, k]).any() else int(np.argmin(err[:, k]))
            q[list(robot.legs[i].joint_ids)] = qs[best, 0, k]
            miss[i] = float(err[best, k])
            clamped[i] = miss[i] > REACH_TOL_M
    if clamped.any():
        i = int(np.flatnonzero(clamped)[0])
        leg = robot.legs[i]
        raise UserError(f"stance: leg {leg.leg} ({leg.name}) cannot stand: its foot misses the standing position "
                        f"(stance.foot_reach_m from its mount, stance.height_m below the body) by "
                        f"{max(miss[i], 1e-4) * 1000:.1f} mm; change the stance or the leg's chain")
    return q
