"""Serial ports for the leg link: the BytePort protocol, FdPort, opening pyserial URLs, mapping legs to ports.

Ports are pyserial URLs opened with ``serial.serial_for_url`` (``/dev/ttyUSB0``, a pty path, ``loop://``,
``socket://host:port`` ...) or ready objects with ``read``/``write``/``in_waiting`` (e.g. FdPort on a pty
master).  Legs may share a port (frames carry the leg id).
"""

from __future__ import annotations

import errno
import fcntl
import os
import select
import struct
import termios
import time
from collections.abc import Collection, Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import Protocol, runtime_checkable

import serial

from modgait.core.errors import UserError

DEFAULT_BAUDRATE = 921600


@runtime_checkable
class BytePort(Protocol):
    """The part of the pyserial port API the streamer and the fake controller use."""

    timeout: float | None

    @property
    def in_waiting(self) -> int:
        """Bytes ready to read without blocking."""
        ...

    def read(self, size: int = 1) -> bytes:
        """Read up to ``size`` bytes, blocking at most ``timeout`` seconds."""
        ...

    def write(self, data: bytes) -> int | None:
        """Write all of ``data``."""
        ...

    def close(self) -> None:
        """Release the port."""
        ...


PortSpec = str | BytePort


class FdPort:
    """Minimal pyserial-like port over a raw POSIX file descriptor (e.g. the master end of a pty)."""

    def __init__(
        self, fd: int, *, timeout: float | None = 0.002, write_timeout: float = 1.0, name: str | None = None
    ) -> None:
        self.fd = fd
        self.timeout = timeout
        self.write_timeout = write_timeout
        self.name = name or f"fd:{fd}"
        self.is_open = True

    @property
    def in_waiting(self) -> int:
        """Bytes ready to read (FIONREAD)."""
        buf = fcntl.ioctl(self.fd, termios.FIONREAD, b"\0\0\0\0")
        return int(struct.unpack("i", buf)[0])

    def read(self, size: int = 1) -> bytes:
        """Read up to ``size`` bytes, waiting at most ``timeout`` s (pyserial semantics); b'' on hang-up."""
        out = bytearray()
        deadline = None if self.timeout is None else time.monotonic() + self.timeout
        while len(out) < size:
            wait = None if deadline is None else max(0.0, deadline - time.monotonic())
            ready, _, _ = select.select([self.fd], [], [], wait)
            if not ready:
                break
            try:
                chunk = os.read(self.fd, size - len(out))
            except OSError as exc:
                if exc.errno == errno.EIO:  # pty peer closed
                    break
                raise
            if not chunk:
                break
            out += chunk
            if deadline is not None and time.monotonic() >= deadline:
                break
        return bytes(out)

    def write(self, data: bytes) -> int:
        """Write everything, raising serial.SerialTimeoutException after ``write_timeout`` s."""
        view = memoryview(data)
        deadline = time.monotonic() + self.write_timeout
        while view:
            _, ready, _ = select.select([], [self.fd], [], max(0.0, deadline - time.monotonic()))
            if not ready:
                raise serial.SerialTimeoutException(f"{self.name}: write timeout")
            n = os.write(self.fd, view)
            view = view[n:]
        return len(data)

    def reset_input_buffer(self) -> None:
        """Discard pending input."""
        while self.in_waiting:
            os.read(self.fd, self.in_waiting)

    def close(self) -> None:
        """Mark closed (the fd belongs to the caller and stays open)."""
        self.is_open = False


def port_name(p: PortSpec) -> str:
    """Display name of a port: the URL itself, else the object's ``name`` / ``port`` attribute, else its repr."""
    return p if isinstance(p, str) else str(getattr(p, "name", None) or getattr(p, "port", None) or repr(p))


def open_port(url: str, baudrate: int = DEFAULT_BAUDRATE, field_name: str = "--port") -> BytePort:
    """Open a pyserial URL / device path (UserError naming the field on failure)."""
    try:
        port: BytePort = serial.serial_for_url(url, baudrate=baudrate, timeout=0.002, write_timeout=1.0)
    except (serial.SerialException, ValueError, OSError) as exc:
        raise UserError(
            f"{field_name}: cannot open {url!r} ({exc}); fix: pass an existing serial device or a "
            "pyserial URL (e.g. /dev/ttyUSB0, /dev/pts/3, loop://)"
        ) from exc
    return port


def resolve_ports(
    legs: Sequence[int], port: PortSpec | None, legs_map: Mapping[int, PortSpec] | None
) -> dict[int, PortSpec]:
    """Port of every leg: its legs_map entry, else ``port``; UserError for unmapped or unknown legs."""
    lm: Mapping[int, PortSpec] = legs_map or {}
    unknown = sorted(set(lm) - set(legs))
    if unknown:
        raise UserError(
            f"--legs-map: leg {unknown[0]} is not in the trajectory (legs {list(legs)}); "
            "fix: map only the trajectory's legs"
        )
    out: dict[int, PortSpec] = {}
    for leg in legs:
        p = lm.get(leg, port)
        if p is None or (isinstance(p, str) and not p.strip()):
            raise UserError(f"--port: leg {leg} has no port; fix: pass --port PORT or add {leg}=PORT to --legs-map")
        out[leg] = p
    return out


@contextmanager
def open_leg_ports(
    specs: Mapping[int, PortSpec], mapped: Collection[int], baudrate: int = DEFAULT_BAUDRATE
) -> Iterator[dict[int, BytePort]]:
    """Open each distinct port URL once, yield {leg: port}, close what was opened on exit (best effort).

    ``mapped`` are the legs whose port came from the legs map (an open failure then names --legs-map).
    """
    opened: dict[str, BytePort] = {}
    try:
        ports: dict[int, BytePort] = {}
        for leg, spec in specs.items():
            if isinstance(spec, str):
                if spec not in opened:
                    opened[spec] = open_port(spec, baudrate, "--legs-map" if leg in mapped else "--port")
                ports[leg] = opened[spec]
            else:
                ports[leg] = spec
        yield ports
    finally:
        for p in opened.values():
            try:
                p.close()
            except Exception:  # closing is best effort
                pass
