"""A rig of ``leg-sim`` processes (the firmware core built for this machine, firmware/host/leg_sim.cpp), each on its
own pty, with its CAN side bridged to fake CyberGear motors on a python-can virtual channel.

    with LegSimRig(binary, legs=range(1, 7)) as rig:
        deploy_trajectory(traj, legs_map=rig.ports())      # or: modgait deploy --legs-map rig.legs_map()
        rig.motor_commands(1, 2)                           # what motor 2 of leg 1 received, with times
    rig.reports[1]                                         # leg-sim's JSON report (written on SIGTERM)
"""

from __future__ import annotations

import json
import os
import select
import shutil
import signal
import subprocess
import tempfile
import time
import uuid
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

import can

from modgait.deploy.cybergear import CommType, MotionCommand, decode_motion, split_id
from modgait.testing.can_gateway import CanSocketGateway
from modgait.testing.fake_cybergear import FakeCyberGearMotor


@dataclass
class SimLeg:
    """One leg-sim process with its gateway and motors."""

    leg: int
    proc: subprocess.Popen[bytes]
    pty_path: str
    gateway: CanSocketGateway
    bus: can.BusABC
    motors: dict[int, FakeCyberGearMotor]
    log_path: Path
    report_path: Path


def _read_line(proc: subprocess.Popen[bytes], deadline: float) -> str:
    assert proc.stdout is not None
    buf = b""
    fd = proc.stdout.fileno()
    while not buf.endswith(b"\n"):
        left = deadline - time.monotonic()
        if left <= 0:
            break
        ready, _, _ = select.select([fd], [], [], left)
        if not ready:
            break
        ch = os.read(fd, 1)
        if not ch:
            break
        buf += ch
    return buf.decode(errors="replace").strip()


@dataclass
class LegSimRig:
    """Start one leg-sim per leg (``args`` for all, ``leg_args`` per leg) with motors at ``initial_angles``.

    Each leg drives ``motor_ids`` (one CAN id per joint), or ``leg_motor_ids[leg]`` for a leg with its own joint
    count (a robot whose legs differ: each board is configured with its leg's motors).
    """

    binary: Path
    legs: Iterable[int]
    motor_ids: Sequence[int] = (1, 2, 3)
    leg_motor_ids: Mapping[int, Sequence[int]] = field(default_factory=dict)
    args: Sequence[str] = ()
    leg_args: Mapping[int, Sequence[str]] = field(default_factory=dict)
    initial_angles: Mapping[int, Sequence[float]] = field(default_factory=dict)
    workdir: Path | None = None
    sims: dict[int, SimLeg] = field(default_factory=dict)
    reports: dict[int, dict[str, Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        # Unix socket paths are limited to ~107 bytes: keep them short, under /tmp
        self._sockdir = tempfile.mkdtemp(prefix="legsim-")
        self._workdir = self.workdir or Path(self._sockdir)

    def start(self, timeout_s: float = 10.0) -> LegSimRig:
        """Start every leg-sim and wait until it is READY (RuntimeError with its stderr if one is not)."""
        deadline = time.monotonic() + timeout_s
        for leg in self.legs:
            channel = f"legsim-{leg}-{uuid.uuid4().hex}"
            ids = self.motors_of(leg)
            motors = {m: FakeCyberGearMotor(channel, m) for m in ids}
            for m, angle in zip(ids, self.initial_angles.get(leg, ()), strict=False):
                motors[m].angle_rad = float(angle)
            for motor in motors.values():
                motor.start()
            bus = can.Bus(interface="virtual", channel=channel)
            sock = os.path.join(self._sockdir, f"can{leg}.sock")
            gateway = CanSocketGateway(sock, bus).start()
            log_path = self._workdir / f"leg{leg}.events.jsonl"
            report_path = self._workdir / f"leg{leg}.report.json"
            cmd = [str(self.binary), "--leg", str(leg), "--pty", "--can-socket", sock,
                   "--motors", ",".join(str(m) for m in ids), "--log", str(log_path),
                   "--report", str(report_path), *self.args, *self.leg_args.get(leg, ())]  # fmt: skip
            proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
            sim = SimLeg(leg, proc, "", gateway, bus, motors, log_path, report_path)
            self.sims[leg] = sim
            first = _read_line(proc, deadline)
            ready = _read_line(proc, deadline)
            if not first.startswith("PTY ") or ready != "READY":
                proc.kill()
                err = proc.communicate(timeout=5)[1].decode(errors="replace")
                raise RuntimeError(f"leg-sim for leg {leg} did not start ({first!r}, {ready!r}): {err.strip()}")
            sim.pty_path = first[4:]
            if not gateway.wait_connected(max(0.1, deadline - time.monotonic())):
                raise RuntimeError(f"leg-sim for leg {leg} did not connect to its CAN gateway")
        return self

    def motors_of(self, leg: int) -> tuple[int, ...]:
        """The CAN ids of ``leg``'s motors, in its joints' order."""
        return tuple(self.leg_motor_ids.get(leg, self.motor_ids))

    def ports(self) -> dict[int, str]:
        """{leg: pty path} for deploy_trajectory(legs_map=...)."""
        return {leg: s.pty_path for leg, s in self.sims.items()}

    def legs_map(self) -> str:
        """The --legs-map argument of ``modgait deploy``."""
        return ",".join(f"{leg}={path}" for leg, path in self.ports().items())

    def events(self, leg: int) -> list[dict[str, Any]]:
        """leg-sim's event log so far (``t`` on the time.monotonic() clock)."""
        path = self.sims[leg].log_path
        if not path.exists():
            return []
        return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]

    def motor_commands(self, leg: int, motor_id: int) -> list[tuple[float, MotionCommand]]:
        """Every type-1 command leg-sim sent to one motor, with the gateway's receive time."""
        out: list[tuple[float, MotionCommand]] = []
        for t, msg in self.sims[leg].gateway.frames("to_bus"):
            ctype, _, target = split_id(msg.arbitration_id)
            if ctype == CommType.MOTION and target == motor_id:
                out.append((t, decode_motion(msg)))
        return out

    def frames_to(self, leg: int, motor_id: int, comm_type: CommType) -> list[tuple[float, can.Message]]:
        """Frames of one communication type leg-sim sent to one motor, with times."""
        return [(t, m) for t, m in self.sims[leg].gateway.frames("to_bus")
                if split_id(m.arbitration_id)[0] == comm_type and split_id(m.arbitration_id)[2] == motor_id]

    def stop(self, timeout_s: float = 5.0) -> dict[int, dict[str, Any]]:
        """SIGTERM every leg-sim, wait, and read its report."""
        for s in self.sims.values():
            if s.proc.poll() is None:
                s.proc.send_signal(signal.SIGTERM)
        for leg, s in self.sims.items():
            try:
                s.proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                s.proc.kill()
                s.proc.wait()
            for stream in (s.proc.stdout, s.proc.stderr):
                if stream is not None:
                    stream.close()
            if s.report_path.exists() and leg not in self.reports:
                self.reports[leg] = json.loads(s.report_path.read_text())
        return self.reports

    def close(self) -> None:
        """Stop the processes, gateways and motors; remove the socket folder."""
        self.stop()
        for s in self.sims.values():
            s.gateway.close()
            for m in s.motors.values():
                m.close()
            s.bus.shutdown()
        shutil.rmtree(self._sockdir, ignore_errors=True)

    def __enter__(self) -> LegSimRig:
        return self.start()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
