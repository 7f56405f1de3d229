"""A deploy session: check and plan a trajectory per leg, dry-run or stream it, ESTOP on failure or Ctrl-C."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from modgait.core.errors import UserError
from modgait.core.trajectory_file import Trajectory
from modgait.deploy.ports import DEFAULT_BAUDRATE, PortSpec, open_leg_ports, port_name, resolve_ports
from modgait.deploy.protocol import (
    ANGLE_MAX_RAD,
    ANGLE_MIN_RAD,
    BROADCAST_LEG,
    MAX_JOINTS,
    OVERHEAD,
    U32_MAX,
    Frame,
    MsgType,
    ProtocolError,
    StartParams,
    decode_frame,
    decode_start_payload,
    decode_targets_payload,
    encode_frame,
    encode_start_payload,
    encode_targets_payload,
)
from modgait.deploy.streamer import DEFAULT_ACK_TIMEOUT_S, DEFAULT_MAX_RETRIES, LegPlan, LegStreamer, LinkError
from modgait.deploy.summary import DeploySummary


class DeployInterrupted(KeyboardInterrupt):
    """Ctrl-C during a deployment; ESTOP has been sent to every leg. Carries the summary."""

    def __init__(self, summary: DeploySummary) -> None:
        super().__init__("deployment interrupted; emergency stop sent")
        self.summary = summary


def plan_legs(traj: Trajectory) -> tuple[dict[int, LegPlan], int, list[str]]:
    """Split per leg, clamp to limits.position_rad and the wire range; return (plans, clamps, warnings)."""
    warnings: list[str] = []
    lim = traj.limits.position_rad
    lo = np.clip(lim[:, 0], ANGLE_MIN_RAD, ANGLE_MAX_RAD)
    hi = np.clip(lim[:, 1], ANGLE_MIN_RAD, ANGLE_MAX_RAD)
    q = np.clip(traj.q_rad, lo, hi)
    clamped = int(np.count_nonzero(q != traj.q_rad))
    if clamped:
        warnings.append(f"clamped {clamped} target value(s) to limits.position_rad")
    if traj.n_samples > 1:
        vel = np.abs(np.diff(q, axis=0)) * traj.rate_hz
        fast = int(np.count_nonzero(np.any(vel > traj.limits.velocity_rad_s * (1 + 1e-9), axis=1)))
        if fast:
            warnings.append(f"{fast} step(s) exceed limits.velocity_rad_s={traj.limits.velocity_rad_s:g}")
    if not traj.success:
        warnings.append("trajectory 'success' is false")
    t0 = float(traj.t_s[0])
    stamps = [int(round((float(t) - t0) * 1000.0)) & U32_MAX for t in traj.t_s]
    period_us = int(round(1e6 / traj.rate_hz))
    plans: dict[int, LegPlan] = {}
    for leg in traj.legs:
        if not 1 <= leg <= 254:
            raise UserError(f"trajectory field 'joint_leg': leg {leg} outside 1..254; fix: renumber the legs")
        cols = traj.leg_columns(leg)
        if len(cols) > MAX_JOINTS:
            raise UserError(f"trajectory field 'joints_per_leg': {len(cols)} > {MAX_JOINTS}; fix: split the leg")
        start = StartParams(
            n_joints=len(cols),
            sample_period_us=period_us,
            kp=traj.limits.kp,
            kd=traj.limits.kd,
            velocity_limit_rad_s=traj.limits.velocity_rad_s,
            torque_limit_nm=traj.limits.torque_nm,
            position_limits_rad=tuple((float(lo[c]), float(hi[c])) for c in cols),
        )
        plans[leg] = LegPlan(leg, cols, start, q[:, cols], stamps)
    return plans, clamped, warnings


def check_deployable(traj: Trajectory, force: bool) -> None:
    """UserError if the simulation says the gait fell or violated the torque limit (unless ``force``)."""
    if force:
        return
    if traj.fell:
        raise UserError(
            "trajectory field 'fell' is true: the robot fell in simulation; refusing to deploy; "
            "fix: choose another solution, or pass --force to deploy anyway"
        )
    if traj.torque_violation > 0:
        raise UserError(
            f"trajectory field 'constraint.torque_violation' is {traj.torque_violation:g} > 0: the "
            "torque limit was exceeded in simulation; refusing to deploy; fix: choose a feasible "
            "solution, or pass --force to deploy anyway"
        )


def _dry_run(plans: Mapping[int, LegPlan], summary: DeploySummary) -> None:
    """Encode every frame the real run would send and decode it back."""
    for leg, plan in plans.items():
        frames = [encode_frame(Frame(MsgType.START, leg, 1, 0, encode_start_payload(plan.start)))]
        if decode_start_payload(decode_frame(frames[0]).payload).n_joints != plan.start.n_joints:
            raise ProtocolError(f"leg {leg}: START round trip failed")
        for k in range(plan.targets.shape[0]):
            data = encode_frame(
                Frame(
                    MsgType.TARGETS,
                    leg,
                    2 + k,
                    plan.timestamps_ms[k],
                    encode_targets_payload(plan.targets[k]),
                )
            )
            back = decode_targets_payload(decode_frame(data).payload)
            if len(back) != plan.targets.shape[1]:
                raise ProtocolError(f"leg {leg} sample {k}: TARGETS round trip failed")
            frames.append(data)
        frames.append(encode_frame(Frame(MsgType.STOP, leg, 2 + plan.targets.shape[0], 0)))
        summary.frames_encoded += len(frames)
        summary.bytes_encoded += sum(len(f) for f in frames)


def _bandwidth_warnings(
    plans: Mapping[int, LegPlan], ports: Mapping[int, PortSpec], rate_hz: float, baudrate: int
) -> list[str]:
    """One warning per named port whose TARGETS traffic needs more than half of the baud rate."""
    by_port: dict[str, int] = {}
    for leg, plan in plans.items():
        if isinstance(ports.get(leg), str):
            name = str(ports[leg])
            by_port[name] = by_port.get(name, 0) + OVERHEAD + 1 + 2 * plan.start.n_joints
    out: list[str] = []
    for name, frame_bytes in by_port.items():
        load = frame_bytes * rate_hz * 10 / baudrate  # 10 bits per byte on the wire (8N1)
        if load > 0.5:
            out.append(
                f"port {name}: TARGETS need {load:.0%} of {baudrate} baud; use a faster baud rate or one port per leg"
            )
    return out


def emergency_stop(
    port: PortSpec | None = None,
    legs_map: Mapping[int, PortSpec] | None = None,
    legs: Sequence[int] | None = None,
    *,
    baudrate: int = DEFAULT_BAUDRATE,
    repeats: int = 3,
    wait_s: float = 0.2,
) -> list[int]:
    """Send ESTOP right away to ``legs`` (default: the legs_map keys, else the broadcast leg id 0xFF).

    Returns the legs that acknowledged it (a broadcast ESTOP is never acknowledged).  UserError if a port
    cannot be opened; I/O errors while sending are ignored (the controllers' watchdogs are the next layer).
    """
    lm: Mapping[int, PortSpec] = legs_map or {}
    targets = list(legs) if legs is not None else (sorted(lm) or [BROADCAST_LEG])
    specs: dict[int, PortSpec] = {}
    for leg in targets:
        p = lm.get(leg, port)
        if p is None:
            raise UserError(f"--port: leg {leg} has no port; fix: pass --port PORT or --legs-map")
        specs[leg] = p
    with open_leg_ports(specs, lm, baudrate) as ports:
        streamer = LegStreamer(ports, first_seq=0)
        confirmed = streamer.emergency_stop(targets, repeats=repeats, wait_s=wait_s)
        return [leg for leg in confirmed if leg != BROADCAST_LEG]


def deploy_trajectory(
    traj: Trajectory,
    port: PortSpec | None = None,
    legs_map: Mapping[int, PortSpec] | None = None,
    dry_run: bool = False,
    force: bool = False,
    realtime: bool = True,
    *,
    baudrate: int = DEFAULT_BAUDRATE,
    ack_timeout_s: float = DEFAULT_ACK_TIMEOUT_S,
    max_retries: int = DEFAULT_MAX_RETRIES,
    on_sample: Callable[[int, int], None] | None = None,
    first_seq: int | None = None,
) -> DeploySummary:
    """Stream ``traj`` to the leg controllers and return a summary (``ok`` False + ``error`` on link failure).

    ``port`` serves every leg not in ``legs_map`` ({leg: port}).  Raises UserError (before anything is sent)
    for a fell / torque-violating trajectory without ``force``, legs without a port, legs_map legs that are not
    in the trajectory, or a port that cannot be opened.  ``dry_run`` validates, clamps and encodes every frame
    without opening any port.  On a link failure ESTOP is sent to all legs.  On Ctrl-C ESTOP is sent to all
    legs and DeployInterrupted (a KeyboardInterrupt) is raised.
    """
    check_deployable(traj, force)
    plans, clamped, warnings = plan_legs(traj)
    legs = sorted(plans)
    summary = DeploySummary(dry_run=dry_run, legs=legs, samples=traj.n_samples, clamped=clamped)
    summary.planned_duration_s = traj.n_samples / traj.rate_hz
    summary.warnings.extend(warnings)
    no_ports = dry_run and port is None and legs_map is None  # a dry run needs no port
    specs: dict[int, PortSpec] = {} if no_ports else resolve_ports(legs, port, legs_map)
    summary.ports = {leg: port_name(p) for leg, p in specs.items()}
    summary.warnings.extend(_bandwidth_warnings(plans, specs, traj.rate_hz, baudrate))
    if dry_run:
        t0 = time.monotonic()
        _dry_run(plans, summary)
        summary.duration_s = time.monotonic() - t0
        summary.ok = True
        return summary

    with open_leg_ports(specs, legs_map or {}, baudrate) as ports:
        streamer = LegStreamer(
            ports, ack_timeout_s=ack_timeout_s, max_retries=max_retries, first_seq=first_seq, summary=summary
        )
        t0 = time.monotonic()
        try:
            streamer.stream(plans, traj.t_s, realtime=realtime, on_sample=on_sample)
            summary.ok = True
        except LinkError as exc:
            summary.error = str(exc)
            streamer.emergency_stop()
        except KeyboardInterrupt as exc:
            summary.error = "interrupted by the user"
            streamer.emergency_stop()
            summary.duration_s = time.monotonic() - t0
            raise DeployInterrupted(summary) from exc
        summary.duration_s = time.monotonic() - t0
        return summary
