"""Fake leg controller: decodes host frames, checks CRC and sequence, ACKs/NACKs, injects faults on purpose.

In-process::

    ctl = FakeLegController(port)   # any pyserial-like object (pty path opened with pyserial, FdPort)
    ctl.start_thread(); ...; ctl.join()

As a subprocess (prints ``READY`` once the port is open, writes a JSON report at exit)::

    python -m modgait.testing.fake_controller --port /dev/pts/5 [--drop-every K] [--corrupt-every K]
        [--drop-ack-every K] [--corrupt-ack-every K] [--drop-byte-every N] [--report FILE] [--timeout-s S]

Sequencing rule (the one the real firmware implements): a START opens a session and sets the next expected
sequence number to START.seq + 1; a TARGETS/STOP frame is applied only if its seq equals the expected one.  A
smaller seq is a duplicate (retransmission after a lost ACK): it is ACKed with status DUPLICATE and not
applied again; a larger one is NACKed with SEQ_GAP.  ESTOP is accepted with any seq and latches the
controller.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import serial

from modgait.core.atomic import atomic_write_text
from modgait.deploy import motor
from modgait.deploy.cybergear import CyberGearBus
from modgait.deploy.ports import BytePort
from modgait.deploy.protocol import (
    BROADCAST_LEG,
    SOF,
    START_PERIOD_US,
    AckStatus,
    ControllerState,
    ControllerStatus,
    Frame,
    FrameDecoder,
    MsgType,
    NackReason,
    ProtocolError,
    StartParams,
    decode_start_payload,
    decode_targets_payload,
    encode_ack,
    encode_frame,
    encode_nack,
    encode_status_payload,
)

LIMIT_TOLERANCE_RAD = 1e-6


def start_plausible(p: StartParams) -> bool:
    """Whether START parameters are within what a CyberGear leg can take (period 1 to 50 ms, the motor's ranges)."""
    finite = all(math.isfinite(v) for v in (p.kp, p.kd, p.velocity_limit_rad_s, p.torque_limit_nm))
    lo, hi = START_PERIOD_US
    return (finite and lo <= p.sample_period_us <= hi and 0 < p.kp <= motor.KP_MAX
            and motor.KD_MIN <= p.kd <= motor.KD_MAX and 0 < p.velocity_limit_rad_s <= motor.V_MAX
            and 0 < p.torque_limit_nm <= motor.T_MAX
            and all(motor.P_MIN <= lo <= hi <= motor.P_MAX for lo, hi in p.position_limits_rad))


@dataclass(frozen=True)
class AppliedTarget:
    """One TARGETS frame the controller applied."""

    seq: int
    timestamp_ms: int
    angles_rad: tuple[float, ...]


@dataclass
class _LegSession:
    state: ControllerState = ControllerState.IDLE
    start_seq: int | None = None
    start_payload: bytes = b""
    expected_seq: int = 0
    params: StartParams | None = None
    applied_in_session: int = 0
    last_stop_seq: int | None = None
    last_applied_seq: int = 0
    last_rx: float = 0.0


@dataclass
class FaultCounters:
    """What the fault injection did and what the controller saw."""

    rx_bytes: int = 0
    rx_bytes_dropped: int = 0
    rx_frames_corrupted: int = 0
    frames_received: int = 0
    frames_dropped: int = 0
    replies_sent: int = 0
    replies_dropped: int = 0
    replies_corrupted: int = 0
    acks: int = 0
    duplicates: int = 0
    nacks: int = 0
    crc_nacks: int = 0


class FakeLegController:
    """A leg controller stand-in that runs against any pyserial-like port.

    Fault injection (0 disables; counters are 1-based, so K=5 hits the 5th, 10th, ...):
      * ``drop_every``: ignore every K-th valid received frame (as if lost on the wire; no reply).
      * ``corrupt_every``: flip a bit (the seq byte) in every K-th received frame *before* decoding, so the
        real CRC check rejects it and a NACK(CRC) is sent.
      * ``drop_ack_every`` / ``corrupt_ack_every``: drop / corrupt every K-th reply (host must retransmit;
        the retransmission is then a duplicate).
      * ``drop_byte_every``: delete every N-th received byte (exercises length/resync recovery).
    ``motors`` optionally maps leg -> CyberGearBus: START starts motors, TARGETS commands them, ESTOP stops. A leg
    with a bus accepts only a START of as many joints as the bus has motors (BAD_PAYLOAD otherwise, as the
    firmware's ``n_motors``); a leg without one accepts any joint count 1..MAX_JOINTS.
    ``status_flags`` optionally maps leg -> the STATUS flags it reports (what the firmware would set after clamping
    or refusing something; the fake itself clamps nothing, so by default it reports 0).
    """

    def __init__(
        self,
        port: BytePort,
        *,
        legs: Iterable[int] | None = None,
        drop_every: int = 0,
        corrupt_every: int = 0,
        drop_ack_every: int = 0,
        corrupt_ack_every: int = 0,
        drop_byte_every: int = 0,
        watchdog_s: float | None = 1.0,
        idle_flush_s: float = 0.01,
        motors: Mapping[int, CyberGearBus] | None = None,
        clock: Callable[[], float] = time.monotonic,
        status_flags: Mapping[int, int] | None = None,
    ) -> None:
        for name, v in (
            ("drop_every", drop_every),
            ("corrupt_every", corrupt_every),
            ("drop_ack_every", drop_ack_every),
            ("corrupt_ack_every", corrupt_ack_every),
            ("drop_byte_every", drop_byte_every),
        ):
            if v < 0:
                raise ValueError(f"{name} must be >= 0")
        self.port = port
        self.legs = None if legs is None else frozenset(legs)
        self.drop_every = drop_every
        self.corrupt_every = corrupt_every
        self.drop_ack_every = drop_ack_every
        self.corrupt_ack_every = corrupt_ack_every
        self.drop_byte_every = drop_byte_every
        self.watchdog_s = watchdog_s
        self.idle_flush_s = idle_flush_s
        self.motors = dict(motors or {})
        self.clock = clock
        self.status_flags = dict(status_flags or {})  # leg -> STATUS flags to report (a firmware that clamped)
        self.decoder = FrameDecoder()
        self.faults = FaultCounters()
        self.sessions: dict[int, _LegSession] = {}
        self.applied: dict[int, list[AppliedTarget]] = {}
        self.starts: dict[int, list[StartParams]] = {}  # every START accepted, per leg
        self.events: list[str] = []
        self.estopped = False
        self.estop_time: float | None = None
        self._crc_seen = 0
        self._prev_byte = -1
        self._corrupt_countdown = 0
        self._sof_count = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._last_rx = clock()
        self._t0 = clock()
        self.error: BaseException | None = None

    # ------------------------------------------------------------------ helpers
    def _now_ms(self) -> int:
        return int((self.clock() - self._t0) * 1000) & 0xFFFFFFFF

    def _session(self, leg: int) -> _LegSession:
        s = self.sessions.get(leg)
        if s is None:
            s = self.sessions[leg] = _LegSession()
            self.applied.setdefault(leg, [])
        return s

    def _reply(self, data: bytes) -> None:
        self.faults.replies_sent += 1
        k = self.faults.replies_sent
        if self.drop_ack_every and k % self.drop_ack_every == 0:
            self.faults.replies_dropped += 1
            return
        if self.corrupt_ack_every and k % self.corrupt_ack_every == 0:
            buf = bytearray(data)
            buf[5] ^= 0x01  # seq byte: CRC at the host must catch it
            data = bytes(buf)
            self.faults.replies_corrupted += 1
        self.port.write(data)

    def _ack(self, f: Frame, status: AckStatus = AckStatus.APPLIED) -> None:
        self.faults.acks += 1
        if status == AckStatus.DUPLICATE:
            self.faults.duplicates += 1
        self._reply(encode_ack(f.leg_id, f.seq, self._now_ms(), f.msg_type, status))

    def _nack(self, leg: int, seq: int, reason: NackReason, expected: int) -> None:
        self.faults.nacks += 1
        self._reply(encode_nack(leg, seq, self._now_ms(), reason, expected))

    def _inject_rx(self, data: bytes) -> bytes:
        if not (self.drop_byte_every or self.corrupt_every):
            self.faults.rx_bytes += len(data)
            return data
        out = bytearray()
        for b in data:
            self.faults.rx_bytes += 1
            if self.drop_byte_every and self.faults.rx_bytes % self.drop_byte_every == 0:
                self.faults.rx_bytes_dropped += 1
                continue
            orig = b
            if self._corrupt_countdown:
                self._corrupt_countdown -= 1
                if self._corrupt_countdown == 0:
                    b ^= 0x01
                    self.faults.rx_frames_corrupted += 1
            if self.corrupt_every and self._prev_byte == SOF[0] and orig == SOF[1]:
                self._sof_count += 1
                if self._sof_count % self.corrupt_every == 0:
                    self._corrupt_countdown = 4  # the 4th byte after SOF is the low byte of seq
            self._prev_byte = orig
            out.append(b)
        return bytes(out)

    # ------------------------------------------------------------------ frame handling
    def status_of(self, leg: int) -> ControllerStatus:
        """STATUS payload contents for ``leg``."""
        s = self._session(leg)
        state = ControllerState.ESTOPPED if self.estopped else s.state
        return ControllerStatus(
            state, s.last_applied_seq, len(self.applied.get(leg, [])), self.decoder.stats.crc_errors,
            self.status_flags.get(leg, 0),
        )

    def handle_frame(self, f: Frame) -> None:
        """Apply one valid frame from the host and send the reply."""
        if self.legs is not None and f.leg_id not in self.legs and f.leg_id != BROADCAST_LEG:
            return  # another controller's frame on a shared line
        self.faults.frames_received += 1
        if self.drop_every and self.faults.frames_received % self.drop_every == 0:
            self.faults.frames_dropped += 1
            return
        now = self.clock()
        t = f.msg_type
        if t == MsgType.ESTOP:
            self._estop(f)
            return
        if f.leg_id == BROADCAST_LEG:
            return
        s = self._session(f.leg_id)
        s.last_rx = now
        if t == MsgType.HEARTBEAT:
            self._reply(encode_frame(Frame(MsgType.HEARTBEAT, f.leg_id, f.seq, self._now_ms())))
            return
        if t == MsgType.STATUS:
            payload = encode_status_payload(self.status_of(f.leg_id))
            self._reply(encode_frame(Frame(MsgType.STATUS, f.leg_id, f.seq, self._now_ms(), payload)))
            return
        if t not in (MsgType.START, MsgType.TARGETS, MsgType.STOP):
            return  # ACK/NACK from someone else: ignore
        if self.estopped:
            self._nack(f.leg_id, f.seq, NackReason.ESTOPPED, s.expected_seq)
            return
        if t == MsgType.START:
            self._start(f, s)
            return
        if s.state != ControllerState.RUNNING:
            if t == MsgType.STOP and s.last_stop_seq == f.seq:
                self._ack(f, AckStatus.DUPLICATE)
            else:
                self._nack(f.leg_id, f.seq, NackReason.NOT_RUNNING, s.expected_seq)
            return
        if f.seq < s.expected_seq:
            self._ack(f, AckStatus.DUPLICATE)
            return
        if f.seq > s.expected_seq:
            self._nack(f.leg_id, f.seq, NackReason.SEQ_GAP, s.expected_seq)
            return
        if t == MsgType.STOP:
            s.state = ControllerState.IDLE
            s.last_stop_seq = f.seq
            s.expected_seq += 1
            self.events.append(f"leg {f.leg_id}: STOP seq {f.seq}")
            self._ack(f)
            return
        try:
            angles = decode_targets_payload(f.payload)
        except ProtocolError:
            self._nack(f.leg_id, f.seq, NackReason.BAD_PAYLOAD, s.expected_seq)
            return
        assert s.params is not None
        if len(angles) != s.params.n_joints:
            self._nack(f.leg_id, f.seq, NackReason.BAD_PAYLOAD, s.expected_seq)
            return
        for a, (lo, hi) in zip(angles, s.params.position_limits_rad, strict=True):
            if a < lo - LIMIT_TOLERANCE_RAD or a > hi + LIMIT_TOLERANCE_RAD:
                self._nack(f.leg_id, f.seq, NackReason.LIMIT, s.expected_seq)
                return
        self.applied[f.leg_id].append(AppliedTarget(f.seq, f.timestamp_ms, angles))
        s.applied_in_session += 1
        s.last_applied_seq = f.seq
        s.expected_seq += 1
        bus = self.motors.get(f.leg_id)
        if bus is not None:
            bus.command_positions(angles, s.params.kp, s.params.kd)
        self._ack(f)

    def _start(self, f: Frame, s: _LegSession) -> None:
        if (
            s.state == ControllerState.RUNNING
            and s.start_seq == f.seq
            and s.start_payload == f.payload
            and s.applied_in_session == 0
        ):
            self._ack(f, AckStatus.DUPLICATE)
            return
        try:
            params = decode_start_payload(f.payload)
        except ProtocolError:
            self._nack(f.leg_id, f.seq, NackReason.BAD_PAYLOAD, s.expected_seq)
            return
        if not start_plausible(params):  # defence in depth: the firmware checks the host's START itself
            self.events.append(f"leg {f.leg_id}: START seq {f.seq} refused: implausible {params}")
            self._nack(f.leg_id, f.seq, NackReason.BAD_PAYLOAD, s.expected_seq)
            return
        bus = self.motors.get(f.leg_id)
        if bus is not None and params.n_joints != len(bus.motor_ids):  # as the firmware: one joint per motor
            self.events.append(f"leg {f.leg_id}: START seq {f.seq} refused: {params.n_joints} joints for "
                               f"{len(bus.motor_ids)} motors")
            self._nack(f.leg_id, f.seq, NackReason.BAD_PAYLOAD, s.expected_seq)
            return
        self.starts.setdefault(f.leg_id, []).append(params)
        s.state = ControllerState.RUNNING
        s.start_seq = f.seq
        s.start_payload = f.payload
        s.expected_seq = f.seq + 1
        s.params = params
        s.applied_in_session = 0
        self.events.append(f"leg {f.leg_id}: START seq {f.seq}, {params.n_joints} joints")
        if bus is not None and not bus.started:
            bus.start()
        self._ack(f)

    def _estop(self, f: Frame) -> None:
        if not self.estopped:
            self.estopped = True
            self.estop_time = self.clock()
            self.events.append(f"ESTOP from leg id {f.leg_id}")
            for s in self.sessions.values():
                s.state = ControllerState.ESTOPPED
            for bus in self.motors.values():
                bus.stop()
        if f.leg_id != BROADCAST_LEG:
            self._ack(f)

    def _check_watchdog(self) -> None:
        if self.watchdog_s is None:
            return
        now = self.clock()
        for leg, s in self.sessions.items():
            if s.state == ControllerState.RUNNING and now - s.last_rx > self.watchdog_s:
                s.state = ControllerState.WATCHDOG
                self.events.append(f"leg {leg}: watchdog ({self.watchdog_s} s without frames)")
                bus = self.motors.get(leg)
                if bus is not None:
                    bus.stop()

    # ------------------------------------------------------------------ I/O loop
    def process(self, data: bytes) -> None:
        """Feed raw received bytes (fault injection first), handle every decoded frame, NACK CRC errors."""
        frames = self.decoder.feed(self._inject_rx(data))
        self._after_decode(frames)

    def _after_decode(self, frames: Sequence[Frame]) -> None:
        new_crc = self.decoder.stats.crc_errors - self._crc_seen
        self._crc_seen = self.decoder.stats.crc_errors
        for _ in range(new_crc):
            self.faults.crc_nacks += 1
            self._nack(BROADCAST_LEG, 0, NackReason.CRC, 0)
        for f in frames:
            self.handle_frame(f)

    def poll(self) -> bool:
        """Read what is available (blocking up to the port timeout); return True if bytes arrived."""
        n = self.port.in_waiting
        data = self.port.read(n if n else 1)
        now = self.clock()
        if data:
            self._last_rx = now
            self.process(data)
        elif self.decoder.pending_bytes and now - self._last_rx > self.idle_flush_s:
            self._after_decode(self.decoder.idle())
            self._last_rx = now
        self._check_watchdog()
        return bool(data)

    def serve(self, *, timeout_s: float | None = None, linger_s: float = 0.05) -> None:
        """Serve until ESTOP (+ ``linger_s`` to ACK repeated ESTOPs), ``stop()``, or ``timeout_s``."""
        if getattr(self.port, "timeout", None) is None or (self.port.timeout or 0) > 0.01:
            self.port.timeout = 0.002
        deadline = None if timeout_s is None else self.clock() + timeout_s
        try:
            while not self._stop.is_set():
                self.poll()
                now = self.clock()
                if self.estop_time is not None and now - self.estop_time >= linger_s:
                    break
                if deadline is not None and now >= deadline:
                    self.events.append("serve timeout")
                    break
        except BaseException as exc:  # surfaced to the test through .error
            self.error = exc
            raise

    def start_thread(self, *, timeout_s: float | None = 30.0, linger_s: float = 0.05) -> threading.Thread:
        """Run serve() in a daemon thread."""
        kwargs = {"timeout_s": timeout_s, "linger_s": linger_s}
        self._thread = threading.Thread(target=self.serve, kwargs=kwargs, name="fake-leg-controller", daemon=True)
        self._thread.start()
        return self._thread

    def stop(self) -> None:
        """Ask serve() to return."""
        self._stop.set()

    def shutdown(self, timeout: float = 5.0) -> None:
        """Stop and wait for the serving thread without raising (for cleanup paths)."""
        self.stop()
        if self._thread is not None:
            self._thread.join(timeout)

    def join(self, timeout: float = 5.0) -> None:
        """Stop and wait for the serving thread; re-raise its exception."""
        self.stop()
        if self._thread is not None:
            self._thread.join(timeout)
        if self.error is not None:
            raise self.error

    def report(self) -> dict[str, Any]:
        """JSON-ready summary: applied targets per leg, counters, events."""
        return {
            "estopped": self.estopped,
            "applied": {
                str(leg): [
                    {"seq": a.seq, "timestamp_ms": a.timestamp_ms, "angles_rad": list(a.angles_rad)} for a in lst
                ]
                for leg, lst in self.applied.items()
            },
            "starts": {str(leg): [asdict(p) for p in lst] for leg, lst in self.starts.items()},
            "states": {str(leg): s.state.name for leg, s in self.sessions.items()},
            "faults": asdict(self.faults),
            "decoder": asdict(self.decoder.stats),
            "events": list(self.events),
        }


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry: serve one pyserial port until ESTOP or timeout; print READY, write the JSON report."""
    ap = argparse.ArgumentParser(prog="python -m modgait.testing.fake_controller", description=__doc__.split("\n")[0])
    ap.add_argument("--port", required=True, help="pyserial URL or device path (e.g. a pty slave /dev/pts/N)")
    ap.add_argument("--baud", type=int, default=921600)
    ap.add_argument("--legs", default="", help="comma-separated leg ids to serve (default: all)")
    ap.add_argument("--drop-every", type=int, default=0)
    ap.add_argument("--corrupt-every", type=int, default=0)
    ap.add_argument("--drop-ack-every", type=int, default=0)
    ap.add_argument("--corrupt-ack-every", type=int, default=0)
    ap.add_argument("--drop-byte-every", type=int, default=0)
    ap.add_argument("--watchdog-s", type=float, default=1.0)
    ap.add_argument("--timeout-s", type=float, default=30.0, help="give up after this long without ESTOP")
    ap.add_argument("--report", default="-", help="write the JSON report here ('-' = stdout)")
    a = ap.parse_args(argv)
    try:
        port = serial.serial_for_url(a.port, baudrate=a.baud, timeout=0.002, write_timeout=1.0)
    except (serial.SerialException, ValueError) as exc:
        print(f"error: --port: cannot open {a.port!r}: {exc}", file=sys.stderr)
        return 2
    legs = [int(x) for x in a.legs.split(",") if x.strip()] or None
    ctl = FakeLegController(
        port,
        legs=legs,
        drop_every=a.drop_every,
        corrupt_every=a.corrupt_every,
        drop_ack_every=a.drop_ack_every,
        corrupt_ack_every=a.corrupt_ack_every,
        drop_byte_every=a.drop_byte_every,
        watchdog_s=a.watchdog_s if a.watchdog_s > 0 else None,
    )
    print("READY", flush=True)
    try:
        ctl.serve(timeout_s=a.timeout_s)
    finally:
        port.close()
        text = json.dumps(ctl.report())
        if a.report == "-":
            print(text, flush=True)
        else:
            atomic_write_text(Path(a.report), text)
    return 0 if ctl.estopped else 1


if __name__ == "__main__":
    raise SystemExit(main())
