"""Analytic inverse / forward kinematics of a twister-pivot-pivot leg (yaw, hip pitch, knee pitch)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from modgait.core.errors import UserError
from modgait.robot.multibody import LegKinematics, MultiBody

_EPS = 1e-4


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


def robot_ik(
    robot: MultiBody, feet_base: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Joint targets (T, n_joints) for foot centres (T, n_legs, 3) in the base frame; clamp mask (T, n_legs)."""
    t = feet_base.shape[0]
    q = np.zeros((t, robot.n_joints))
    clamped = np.zeros((t, robot.n_legs), dtype=bool)
    for i, leg in enumerate(robot.legs):  # loop over legs (few), vectorised over time
        ranges = np.array([robot.joints[j].range_rad for j in leg.joint_ids])
        qi, ci = leg_ik(leg, base_to_leg(leg, feet_base[:, i, :]), ranges)
        q[:, list(leg.joint_ids)] = qi
        clamped[:, i] = ci
    return q, clamped


def standing_pose(robot: MultiBody) -> NDArray[np.float64]:
    """Joint angles (n_joints,) of the nominal standing posture."""
    feet = np.array([leg.stand_foot_base for leg in robot.legs])[None]
    q, clamped = robot_ik(robot, feet)
    if clamped.any():

        bad = [robot.legs[i].name for i in np.flatnonzero(clamped[0])]
        raise UserError(f"stance: the standing pose is unreachable for legs {bad}; change stance.foot_reach_m "
                        "or stance.height_m")
    return np.asarray(q[0], dtype=float)
