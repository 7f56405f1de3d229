"""Objectives and metrics from a Trace (pure numpy): speed, stability, load, torque constraint, success."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from pydantic import BaseModel, Field

from modgait.core.validation import STRICT
from modgait.objectives.support import project_along_gravity, signed_distance
from modgait.objectives.table import OBJECTIVES, failed_value, sign
from modgait.sim.trace import Trace, quat_to_mat
from modgait.terrain.terrain import TerrainConfig

PEAK_PERCENTILE = 99.0  # robust peak statistic (touch-down spikes are time-step artefacts, see docs)
STABILITY_STRIDE = 4  # f_stability samples every 4th control step (60 Hz at 240 Hz); see docs/objectives.md


class ObjectiveSettings(BaseModel):
    """Constants of the objectives and failure criteria (docs/design.md)."""

    model_config = STRICT

    v_ref_m_s: float = Field(default=0.15, gt=0)
    drift_weight: float = Field(default=0.5, ge=0, description="lambda in f_speed")
    torque_max_nm: float = Field(default=12.0, gt=0, description="tau_max of the torque constraint")
    tilt_limit_deg: float = Field(default=45.0, gt=0, le=180)
    min_height_frac: float = Field(default=0.35, ge=0, lt=1, description="fell if base lower than this x stand")
    min_cycles: float = Field(default=1.0, ge=0, le=20, description="cycle constraint: the walking window must "
                              "cover this many gait cycles (0 disables)")


@dataclass
class Geometry:
    """Per-robot constants the objectives need."""

    weight_n: float
    d_nom_m: float
    stand_height_m: float
    base_half_length_m: float
    foot_radius_m: float
    step_edge_x_m: float | None = None
    step_height_m: float = 0.0


@dataclass
class Metrics:
    """Everything recorded for one evaluation."""

    status: str
    speed: float
    stability: float
    load: float
    torque_violation: float
    peak_load: float
    max_torque_nm: float
    fell: bool
    success: bool
    distance_x_m: float
    distance_y_m: float
    duration_s: float
    clamped_targets: int = 0
    ik_error_m: float = 0.0  # p99 distance between planned and reachable foot positions (0.1 um resolution)
    period_s: float = float("nan")  # gait cycle period T
    cycles_evaluated: float = 0.0  # walking window / T
    cycle_violation: float = 0.0  # min_cycles - cycles_evaluated (<= 0: enough of the gait was simulated)
    max_connector_force_n: float = 0.0
    max_bending_moment_nm: float = 0.0
    peak_force_n: list[float] = field(default_factory=list)
    peak_bending_nm: list[float] = field(default_factory=list)
    fell_reason: str = ""
    message: str = ""
    engine_warnings: dict[str, int] = field(default_factory=dict)

    def objectives(self) -> list[float]:
        """J = [-speed, -stability, load] (minimised; signs from objectives/table.py)."""
        return [sign(o) * float(getattr(self, o)) for o in OBJECTIVES]

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly dict."""
        return asdict(self)


FAILED_VIOLATION = 1.0e3


def failed_metrics(status: str, message: str, clamped: int = 0, ik_error_m: float = 0.0) -> Metrics:
    """Finite worst-case record for a simulation that failed (never NaN into the optimiser)."""
    return Metrics(status, failed_value("speed"), failed_value("stability"), failed_value("load"),
                   FAILED_VIOLATION, float("nan"), float("nan"), True, False, 0.0, 0.0, 0.0, clamped,
                   ik_error_m=round(float(ik_error_m), 7), cycle_violation=FAILED_VIOLATION, message=message)


def speed(tr: Trace, s: ObjectiveSettings) -> tuple[float, float, float]:
    """f_speed = v_fwd - lambda * v_drift^2 (normalised by v_ref) and the CoM displacement (dx, dy)."""
    w = tr.window()
    com = tr.com[w]
    t_eval = (com.shape[0] - 1) * tr.dt
    dx, dy = float(com[-1, 0] - com[0, 0]), float(com[-1, 1] - com[0, 1])
    v_fwd = dx / (t_eval * s.v_ref_m_s)
    v_drift = abs(dy) / (t_eval * s.v_ref_m_s)
    return v_fwd - s.drift_weight * v_drift**2, dx, dy


def stability_series(tr: Trace) -> np.ndarray:
    """Signed distance d_k (m) of the CoM projection to the support polygon at every sample of the window."""
    w = slice(tr.walk_start, tr.n_steps, STABILITY_STRIDE)
    com = project_along_gravity(tr.com[w], tr.gravity)
    feet = project_along_gravity(tr.foot_pos[w], tr.gravity)
    return signed_distance(com, feet, tr.foot_contact[w])


def load_series(tr: Trace, weight_n: float) -> np.ndarray:
    """Sum over joints of |F_j(t)| / W over the window."""
    return np.asarray(np.linalg.norm(tr.joint_force[tr.window()], axis=-1).sum(-1) / weight_n)


def bending_moment(tr: Trace) -> np.ndarray:
    """Moment at each connector perpendicular to its joint axis (T, n_joints), window only."""
    m = tr.joint_moment[tr.window()]
    m2 = np.einsum("tjk,tjk->tj", m, m)
    ma = np.einsum("tjk,jk->tj", m, tr.joint_axis)
    return np.asarray(np.sqrt(np.maximum(m2 - ma * ma, 0.0)))


def fell(tr: Trace, geo: Geometry, s: ObjectiveSettings) -> tuple[bool, str]:
    """Body tilt beyond the limit, body too low above the ground under it, or a non-foot ground contact."""
    w = tr.window()
    up = quat_to_mat(tr.base_quat[w])[:, :, 2]
    tilt = np.degrees(np.arccos(np.clip(up[:, 2], -1, 1)))
    if tilt.max() > s.tilt_limit_deg:
        return True, f"tilt {tilt.max():.0f} deg"
    pos = tr.base_pos[w]
    floor = np.zeros(len(pos))
    if geo.step_edge_x_m is not None:
        floor = np.where(pos[:, 0] > geo.step_edge_x_m, geo.step_height_m, 0.0)
    low = (pos[:, 2] - floor).min()
    if low < s.min_height_frac * geo.stand_height_m:
        return True, f"body {low:.3f} m above ground"
    if tr.nonfoot_contact[w].any():
        return True, "non-foot ground contact"
    return False, ""


def compute_metrics(tr: Trace, geo: Geometry, terrain: TerrainConfig, s: ObjectiveSettings,
                    clamped: int = 0, period_s: float | None = None, ik_error_m: float = 0.0) -> Metrics:
    """All objectives, the constraint and the recorded metrics of one evaluation (period_s: the gait's T;
    clamped, ik_error_m: what the planner could not reach)."""
    if tr.status != "ok":
        return failed_metrics(tr.status, tr.message, clamped, ik_error_m)
    w = tr.window()
    f_speed, dx, dy = speed(tr, s)
    f_stab = float(stability_series(tr).mean() / geo.d_nom_m)
    f = tr.joint_force[w]
    force = np.sqrt(np.einsum("tjk,tjk->tj", f, f))
    load_t = force.sum(-1) / geo.weight_n
    bend = bending_moment(tr)
    tau = np.abs(tr.tau_demand[w]).max()
    is_fell, why = fell(tr, geo, s)
    vals = [f_speed, f_stab, float(load_t.mean()), float(tau)]
    if not np.all(np.isfinite(vals)):
        return failed_metrics("diverged", "non-finite objective", clamped, ik_error_m)
    cycles = float((tr.n_steps - tr.walk_start) * tr.dt / period_s) if period_s else float("nan")
    peak_f = np.percentile(force, PEAK_PERCENTILE, axis=0)
    peak_m = np.percentile(bend, PEAK_PERCENTILE, axis=0)
    success = not is_fell
    if terrain.kind == "slope":
        success = success and dx > 0
    elif terrain.kind == "step" and geo.step_edge_x_m is not None:
        end_feet = tr.foot_pos[-1]
        base_rear = tr.base_pos[-1, 0] - geo.base_half_length_m
        on_top = (end_feet[:, 0] > geo.step_edge_x_m + geo.foot_radius_m) & (
            end_feet[:, 2] > geo.step_height_m + 0.5 * geo.foot_radius_m)
        success = success and bool(on_top.all()) and base_rear > geo.step_edge_x_m
    return Metrics(
        status="ok",
        speed=float(f_speed),
        stability=f_stab,
        load=float(load_t.mean()),
        torque_violation=float(tau / s.torque_max_nm - 1.0),
        peak_load=float(np.percentile(load_t, PEAK_PERCENTILE)),
        max_torque_nm=float(tau),
        fell=is_fell,
        success=bool(success),
        distance_x_m=dx,
        distance_y_m=dy,
        duration_s=float((tr.n_steps - tr.walk_start - 1) * tr.dt),
        clamped_targets=int(clamped),
        ik_error_m=round(float(ik_error_m), 7),
        period_s=float(period_s) if period_s else float("nan"),
        cycles_evaluated=cycles,
        cycle_violation=float(s.min_cycles - cycles) if period_s else 0.0,
        max_connector_force_n=float(peak_f.max()),
        max_bending_moment_nm=float(peak_m.max()),
        peak_force_n=[round(float(v), 4) for v in peak_f],
        peak_bending_nm=[round(float(v), 4) for v in peak_m],
        fell_reason=why,
        engine_warnings=dict(tr.warnings),
    )
