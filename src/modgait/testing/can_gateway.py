"""A CAN gateway: a python-can bus on one side, a Unix SOCK_SEQPACKET socket of Linux ``struct can_frame`` records
on the other (the CAN side of the firmware's host build, ``leg-sim``), with a timestamped log of every frame.

    gw = CanSocketGateway(path, can.Bus(interface="virtual", channel=ch)).start()   # leg-sim --can-socket path
    ...; gw.close()

Frames from the socket are sent on the bus (so fake motors on the same virtual channel receive them); frames
received on the bus go to the socket. ``log`` holds ``(time.monotonic(), direction, can.Message)`` with
direction ``"to_bus"`` (sent by leg-sim) or ``"to_socket"`` (sent by a motor).
"""

from __future__ import annotations

import os
import socket
import struct
import threading
import time
from collections.abc import Callable

import can

CAN_EFF_FLAG = 0x80000000
CAN_EFF_MASK = 0x1FFFFFFF
CAN_SFF_MASK = 0x7FF
#: Linux ``struct can_frame``: can_id (u32, native order, EFF flag in bit 31), len (u8), 3 pad bytes, 8 data bytes.
CAN_FRAME = struct.Struct("=IB3x8s")


def pack_can_frame(msg: can.Message) -> bytes:
    """One ``struct can_frame`` record for a python-can message."""
    can_id = (msg.arbitration_id & CAN_EFF_MASK) | CAN_EFF_FLAG if msg.is_extended_id else msg.arbitration_id
    return CAN_FRAME.pack(can_id, msg.dlc, bytes(msg.data).ljust(8, b"\0"))


def unpack_can_frame(data: bytes) -> can.Message:
    """The python-can message of one ``struct can_frame`` record."""
    can_id, dlc, payload = CAN_FRAME.unpack(data)
    ext = bool(can_id & CAN_EFF_FLAG)
    return can.Message(
        arbitration_id=can_id & (CAN_EFF_MASK if ext else CAN_SFF_MASK),
        is_extended_id=ext,
        dlc=dlc,
        data=payload[:dlc],
    )


class CanSocketGateway:
    """Bridge between a python-can bus and one client on a Unix seqpacket socket (see the module docstring)."""

    def __init__(self, path: str, bus: can.BusABC, *, clock: Callable[[], float] = time.monotonic) -> None:
        self.path = path
        self.bus = bus
        self.clock = clock
        self.log: list[tuple[float, str, can.Message]] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._server = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        if os.path.exists(path):
            os.unlink(path)
        self._server.bind(path)
        self._server.listen(1)
        self._client: socket.socket | None = None
        self._connected = threading.Event()
        self._threads: list[threading.Thread] = []

    def start(self) -> CanSocketGateway:
        """Accept the client and forward frames both ways in background threads."""
        for target in (self._socket_to_bus, self._bus_to_socket):
            t = threading.Thread(target=target, name=f"can-gateway-{target.__name__}", daemon=True)
            t.start()
            self._threads.append(t)
        return self

    def wait_connected(self, timeout_s: float) -> bool:
        """True once the client (leg-sim) has connected."""
        return self._connected.wait(timeout_s)

    def _record(self, direction: str, msg: can.Message) -> None:
        with self._lock:
            self.log.append((self.clock(), direction, msg))

    def _socket_to_bus(self) -> None:
        self._server.settimeout(0.1)
        while not self._stop.is_set() and self._client is None:
            try:
                self._client, _ = self._server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
        client = self._client
        if client is None:
            return
        self._connected.set()
        client.settimeout(0.1)
        while not self._stop.is_set():
            try:
                data = client.recv(CAN_FRAME.size)
            except TimeoutError:
                continue
            except OSError:
                return
            if not data:
                return  # leg-sim closed the socket
            if len(data) != CAN_FRAME.size:
                continue
            msg = unpack_can_frame(data)
            self._record("to_bus", msg)
            self.bus.send(msg)

    def _bus_to_socket(self) -> None:
        while not self._stop.is_set():
            msg = self.bus.recv(timeout=0.05)
            if msg is None:
                continue
            self._record("to_socket", msg)
            client = self._client
            if client is not None:
                try:
                    client.send(pack_can_frame(msg))
                except OSError:
                    pass  # leg-sim gone: the motor's reply is lost, as on a bus without its host

    def frames(self, direction: str = "to_bus") -> list[tuple[float, can.Message]]:
        """A snapshot of the logged frames of one direction, in order."""
        with self._lock:
            return [(t, m) for t, d, m in self.log if d == direction]

    def close(self) -> None:
        """Stop forwarding, close the sockets (the bus stays open: it belongs to the caller)."""
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2.0)
        for s in (self._client, self._server):
            if s is not None:
                try:
                    s.close()
                except OSError:
                    pass
        if os.path.exists(self.path):
            os.unlink(self.path)
