"""A fake CyberGear motor on a python-can bus (e.g. the ``virtual`` interface) answering like the real one."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from types import TracebackType

import can

from modgait.deploy.cybergear import (
    CAN_TIMEOUT_UNIT_S,
    PARAM_CAN_TIMEOUT,
    PARAM_RUN_MODE,
    CommType,
    MotionCommand,
    MotorFeedback,
    MotorMode,
    ParamWrite,
    decode_motion,
    decode_write_param,
    encode_feedback,
    split_id,
)
from modgait.deploy.motor import T_MAX, T_MIN


class FakeCyberGearMotor:
    """Simulated motor: answers type 1/3/4/6/18 frames addressed to ``motor_id`` with type 2 feedback.

    Dynamics are ideal (the angle jumps to the commanded angle); the reported torque is the PD law
    ``kp*(target-angle) + kd*(v_target-v) + t_ff`` clamped to +-12 N m.  When the ``can_timeout`` parameter is
    non-zero and no frame arrives for that long while enabled, the motor drops to reset mode (``timed_out``).
    """

    def __init__(
        self,
        channel: str,
        motor_id: int,
        *,
        interface: str = "virtual",
        temperature_c: float = 30.0,
        can_timeout_unit_s: float = CAN_TIMEOUT_UNIT_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.motor_id = motor_id
        self.bus = can.Bus(interface=interface, channel=channel)
        self.temperature_c = temperature_c
        self.can_timeout_unit_s = can_timeout_unit_s
        self.clock = clock
        self.angle_rad = 0.0
        self.velocity_rad_s = 0.0
        self.torque_nm = 0.0
        self.mode = MotorMode.RESET
        self.faults = 0
        self.run_mode = 0
        self.params: dict[int, float | int] = {}
        self.received: list[can.Message] = []
        self.commands: list[MotionCommand] = []
        self.param_writes: list[ParamWrite] = []
        self.zero_sets = 0
        self.timed_out = False
        self.host_id: int | None = None
        self._last_rx = clock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()

    # ------------------------------------------------------------------ protocol
    def feedback(self) -> MotorFeedback:
        """The feedback frame contents for the current state."""
        return MotorFeedback(
            motor_id=self.motor_id,
            host_id=self.host_id or 0,
            angle_rad=self.angle_rad,
            velocity_rad_s=self.velocity_rad_s,
            torque_nm=self.torque_nm,
            temperature_c=self.temperature_c,
            faults=self.faults,
            mode=self.mode,
        )

    def handle(self, msg: can.Message) -> can.Message | None:
        """Apply one received frame; return the feedback frame to send (None if not addressed to us)."""
        if not msg.is_extended_id or len(msg.data) != 8:
            return None
        ctype, data2, target = split_id(msg.arbitration_id)
        if target != self.motor_id or ctype == CommType.FEEDBACK:
            return None
        with self._lock:
            self.received.append(msg)
            self._last_rx = self.clock()
            if ctype == CommType.MOTION:
                cmd = decode_motion(msg)
                self.commands.append(cmd)
                if self.mode == MotorMode.MOTOR:
                    tau = cmd.kp * (cmd.angle_rad - self.angle_rad) + cmd.kd * (
                        cmd.velocity_rad_s - self.velocity_rad_s
                    )
                    self.torque_nm = min(T_MAX, max(T_MIN, tau + cmd.torque_nm))
                    self.angle_rad = cmd.angle_rad
                    self.velocity_rad_s = cmd.velocity_rad_s
            elif ctype == CommType.ENABLE:
                self.host_id = data2 & 0xFF
                self.mode = MotorMode.MOTOR
                self.timed_out = False
            elif ctype == CommType.STOP:
                self.host_id = data2 & 0xFF
                self.mode = MotorMode.RESET
                self.torque_nm = 0.0
                self.velocity_rad_s = 0.0
                if msg.data[0] == 1:
                    self.faults = 0
            elif ctype == CommType.SET_ZERO:
                self.host_id = data2 & 0xFF
                self.angle_rad = 0.0
                self.zero_sets += 1
            elif ctype == CommType.WRITE_PARAM:
                self.host_id = data2 & 0xFF
                pw = decode_write_param(msg)
                self.param_writes.append(pw)
                self.params[pw.index] = pw.value
                if pw.index == PARAM_RUN_MODE:
                    self.run_mode = int(pw.value)
            else:
                return None
            return encode_feedback(self.feedback())

    def check_timeout(self) -> None:
        """Emulate the CAN timeout: drop to reset mode after can_timeout of silence while enabled."""
        raw = self.params.get(PARAM_CAN_TIMEOUT, 0)
        with self._lock:
            if self.mode != MotorMode.MOTOR or not raw:
                return
            if self.clock() - self._last_rx > float(raw) * self.can_timeout_unit_s:
                self.mode = MotorMode.RESET
                self.torque_nm = 0.0
                self.velocity_rad_s = 0.0
                self.timed_out = True

    # ------------------------------------------------------------------ thread
    def _run(self) -> None:
        while not self._stop.is_set():
            msg = self.bus.recv(timeout=0.005)
            if msg is not None:
                reply = self.handle(msg)
                if reply is not None:
                    self.bus.send(reply)
            self.check_timeout()

    def start(self) -> FakeCyberGearMotor:
        """Answer frames in a background thread."""
        self._thread = threading.Thread(target=self._run, name=f"fake-cybergear-{self.motor_id}", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop the thread and shut the bus down."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.bus.shutdown()

    def __enter__(self) -> FakeCyberGearMotor:
        return self.start()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    @property
    def enabled(self) -> bool:
        """True while in motor (run) mode."""
        return self.mode == MotorMode.MOTOR

    def __repr__(self) -> str:
        return f"FakeCyberGearMotor(id={self.motor_id}, mode={self.mode.name}, angle={self.angle_rad:.4f})"
