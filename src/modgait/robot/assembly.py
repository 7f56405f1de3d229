"""Assemble a RobotConfig from catalogue modules into an engine-neutral MultiBody."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from modgait.core.errors import UserError
from modgait.robot.catalogue import (
    BodyModule,
    Catalogue,
    FootModule,
    JointModule,
    LinkModule,
    default_catalogue,
    load_catalogue,
)
from modgait.robot.config import RobotConfig, load_robot_config
from modgait.robot.multibody import Body, Geom, Joint, JointRole, LegKinematics, MultiBody, Vec3

_AXES = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}


def _solid_inertia(kind: str, mass: float, size: tuple[float, ...], axis: str) -> np.ndarray:
    """Diagonal inertia (about the shape's centre, body axes) of a solid box / cylinder / sphere."""
    if kind == "sphere":
        i = 0.4 * mass * size[0] ** 2
        return np.diag([i, i, i])
    if kind == "box":
        a, b, c = (2 * s for s in size)
        return np.diag([mass * (b * b + c * c), mass * (a * a + c * c), mass * (a * a + b * b)]) / 12.0
    r, half = size
    ax = mass * r * r / 2.0
    perp = mass * (3 * r * r + (2 * half) ** 2) / 12.0
    d = {k: perp for k in "xyz"}
    d[axis] = ax
    return np.diag([d["x"], d["y"], d["z"]])


class _BodyBuilder:
    """Accumulates the point masses and shapes of the modules rigidly attached to one body."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.parts: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.geoms: list[Geom] = []

    def add(self, geom: Geom, mass: float, axis: str, inertia: tuple[float, float, float] | None) -> None:
        self.geoms.append(geom)
        local = np.diag(inertia) if inertia is not None else _solid_inertia(geom.kind, mass, geom.size, axis)
        self.parts.append((mass, np.array(geom.pos), local))

    def mass_properties(self) -> tuple[float, Vec3, tuple[float, float, float, float, float, float]]:
        m = float(sum(p[0] for p in self.parts))
        com = np.sum([p[0] * p[1] for p in self.parts], axis=0) / m
        inertia = np.zeros((3, 3))
        for mass, pos, local in self.parts:
            d = pos - com
            inertia += local + mass * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
        full = (inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2])
        return m, (float(com[0]), float(com[1]), float(com[2])), tuple(float(v) for v in full)  # type: ignore[return-value]


AnyModule = BodyModule | JointModule | LinkModule | FootModule


def _check_chain(cfg: RobotConfig, cat: Catalogue, leg_index: int) -> list[AnyModule]:
    leg = cfg.legs[leg_index]
    field = f"legs[{leg_index}].chain"
    mods = [cat.get(name, field) for name in leg.chain]
    kinds = [m.type for m in mods]
    joints = [k for k in kinds if k in ("twister", "pivot")]
    ok = (
        joints == ["twister", "pivot", "pivot"]
        and kinds[0] == "twister"
        and kinds[-1] == "foot"
        and kinds.count("foot") == 1
        and "body" not in kinds
    )
    if not ok:
        raise UserError(
            f"{field}: got {' -> '.join(kinds)}; modgait's analytic IK needs "
            "twister, link..., pivot, link..., pivot, link..., foot"
        )
    return mods


def assemble(cfg: RobotConfig, catalogue: Catalogue | None = None) -> MultiBody:
    """Build the MultiBody of a robot config (base body first, then each leg's joint bodies)."""
    cat = catalogue or default_catalogue()
    body_mod = cat.get(cfg.body, "body")
    if not isinstance(body_mod, BodyModule):
        raise UserError(f"body: module '{cfg.body}' is a {body_mod.type}, expected a body module")
    half = tuple(s / 2 for s in body_mod.size_m)
    base = _BodyBuilder("base")
    base.add(Geom("base_box", "box", half, (0.0, 0.0, 0.0), rgba=(0.25, 0.3, 0.35, 1)), body_mod.mass_kg,
             "z", body_mod.inertia_kgm2)
    if cfg.payload_kg > 0:
        base.parts.append((cfg.payload_kg, np.zeros(3), np.zeros((3, 3))))
    builders: list[tuple[_BodyBuilder, int, Vec3, float, Joint | None]] = [(base, -1, (0, 0, 0), 0.0, None)]
    joints: list[Joint] = []
    joint_body: list[int] = []
    legs: list[LegKinematics] = []
    roles: tuple[JointRole, ...] = ("yaw", "hip", "knee")
    for li, leg in enumerate(cfg.legs):
        mods = _check_chain(cfg, cat, li)
        n = li + 1
        cursor = 0.0  # distance along the leg's x axis from the current body's origin
        current = -1
        seg = [0.0, 0.0, 0.0]  # coxa, femur, tibia lengths
        jids: list[int] = []
        foot_r, foot_mu = 0.0, 1.0
        for k, mod in enumerate(mods):
            if isinstance(mod, JointModule):
                role = roles[len(jids)]
                jname = f"leg{n}_{role}"
                axis: Vec3 = (0.0, 0.0, 1.0) if mod.type == "twister" else (0.0, -1.0, 0.0)
                lo, hi = (math.radians(a) for a in mod.range_deg)
                joint = Joint(jname, n, role, axis, (lo, hi), mod.kp_nm_per_rad, mod.kd_nms_per_rad,
                              mod.peak_torque_nm, mod.velocity_limit_rad_s, mod.armature_kgm2,
                              mod.acceleration_limit_rad_s2)
                bb = _BodyBuilder(f"leg{n}_{role}")
                if current == -1:
                    parent, pos, yaw = 0, leg.mount_xyz_m, math.radians(leg.mount_yaw_deg)
                else:
                    parent, pos, yaw = current, (cursor, 0.0, 0.0), 0.0
                motor_axis = "z" if mod.type == "twister" else "y"
                bb.add(Geom(f"{jname}_motor", "cylinder", (mod.radius_m, mod.length_m / 2), (0.0, 0.0, 0.0),
                            axis=tuple(_AXES[motor_axis]), rgba=(0.85, 0.45, 0.1, 1)),
                       mod.mass_kg, motor_axis, mod.inertia_kgm2)
                builders.append((bb, parent, pos, yaw, joint))
                current = len(builders) - 1
                joints.append(joint)
                joint_body.append(current)
                jids.append(len(joints) - 1)
                cursor = 0.0
            elif isinstance(mod, LinkModule):
                bb = builders[current][0]
                mid = cursor + mod.length_m / 2
                bb.add(Geom(f"leg{n}_link{k}", "capsule", (mod.radius_m, mod.length_m / 2), (mid, 0.0, 0.0),
                            axis=(1.0, 0.0, 0.0)), mod.mass_kg, "x", mod.inertia_kgm2)
                cursor += mod.length_m
                seg[len(jids) - 1] += mod.length_m
            elif isinstance(mod, FootModule):
                bb = builders[current][0]
                bb.add(Geom(f"leg{n}_foot", "sphere", (mod.radius_m,), (cursor, 0.0, 0.0), is_foot=True,
                            rgba=(0.1, 0.1, 0.1, 1)), mod.mass_kg, "x", mod.inertia_kgm2)
                foot_r, foot_mu = mod.radius_m, mod.friction
        yaw = math.radians(leg.mount_yaw_deg)
        reach = cfg.stance.foot_reach_m
        z = -cfg.stance.height_m + foot_r
        stand = (leg.mount_xyz_m[0] + reach * math.cos(yaw), leg.mount_xyz_m[1] + reach * math.sin(yaw),
                 leg.mount_xyz_m[2] + z)
        if min(seg) <= 0:
            raise UserError(f"legs[{li}].chain: every segment between joints needs a link module")
        legs.append(LegKinematics(n, leg.name, leg.mount_xyz_m, yaw, seg[0], seg[1], seg[2], foot_r,
                                  (jids[0], jids[1], jids[2]), current, foot_mu, stand))
    bodies = []
    for bb, parent, pos, yaw, jnt in builders:
        m, com, inertia = bb.mass_properties()
        bodies.append(Body(bb.name, parent, tuple(float(p) for p in pos), yaw, m, com, inertia,  # type: ignore[arg-type]
                           tuple(bb.geoms), jnt))
    return MultiBody(cfg.name, tuple(bodies), tuple(joints), tuple(joint_body), tuple(legs),
                     cfg.stance.height_m, half, cfg.payload_kg)  # type: ignore[arg-type]


def build_robot(spec: str) -> MultiBody:
    """Load a preset name or TOML path and assemble it (with the file's extra catalogue, if any)."""
    cfg, path = load_robot_config(spec)
    cat = None
    if cfg.catalogue is not None:
        base = path.parent if path is not None else Path.cwd()
        cat = load_catalogue(base / cfg.catalogue)
    return assemble(cfg, cat)
