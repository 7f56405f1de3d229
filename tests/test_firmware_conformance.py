"""Conformance: the firmware's C++ codecs (through firmware/build/fw-codec) and the Python ones produce byte-identical
frames for generated messages, and each decodes the other's; the two frame decoders agree on damaged streams."""

import json
import struct
import subprocess

import can
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from modgait.deploy import cybergear as cg
from modgait.deploy import protocol as pr

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

u8 = st.integers(0, 255)
u32 = st.integers(0, 0xFFFFFFFF)
angle = st.floats(-17.0, 17.0, allow_nan=False)  # the wire range is -16.384 .. 16.3835: both must refuse the rest
f32 = st.floats(-1e30, 1e30, allow_nan=False, width=32)


class Codec:
    """fw-codec as a line-oriented subprocess."""

    def __init__(self, path: str) -> None:
        self.proc = subprocess.Popen([path], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)

    def __call__(self, line: str) -> str:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        return self.proc.stdout.readline().strip()

    def frame(self, line: str) -> bytes | None:
        out = self(line)
        return None if out == "err" else bytes.fromhex(out.split()[1])

    def close(self) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.close()
        self.proc.wait(timeout=5)


@pytest.fixture(scope="module")
def codec(firmware_bin):
    c = Codec(str(firmware_bin / "fw-codec"))
    yield c
    c.close()


def _h(x: float) -> str:
    return float(x).hex()


def _py(fn, *args):
    try:
        return fn(*args)
    except pr.ProtocolError:
        return None


def test_crc_check_value(codec):
    assert codec("crc " + b"123456789".hex()) == f"ok {0x29B1}"


@SETTINGS
@given(leg=u8, seq=u32, ts=u32, angles=st.lists(angle, min_size=1, max_size=pr.MAX_JOINTS))
def test_targets_frames_are_byte_identical(codec, leg, seq, ts, angles):
    cc = codec.frame(f"targets {leg} {seq} {ts} {len(angles)} " + " ".join(map(_h, angles)))
    py = _py(pr.encode_targets, leg, seq, ts, angles)
    assert cc == py
    if py is not None:  # each decodes the other's
        dec = json.loads(codec("decode " + py.hex())[3:])
        assert [float.fromhex(a) for a in dec["frames"][0]["angles"]] == list(
            pr.decode_targets_payload(pr.decode_frame(cc).payload)
        )


start_values = st.fixed_dictionaries({
    "n": st.integers(1, pr.MAX_JOINTS),
    "flags": u8,
    "period": st.integers(1000, 50000),
    "kp": st.floats(0.01, 500.0), "kd": st.floats(0.0, 5.0),
    "vlim": st.floats(0.01, 30.0), "tlim": st.floats(0.01, 12.0),
    "lim": st.floats(0.0, 16.0),
})  # fmt: skip


@SETTINGS
@given(leg=u8, seq=u32, v=start_values)
def test_start_frames_are_byte_identical(codec, leg, seq, v):
    limits = tuple((-v["lim"] * (j + 1) / v["n"], v["lim"] * (j + 1) / v["n"]) for j in range(v["n"]))
    p = pr.StartParams(v["n"], v["period"], v["kp"], v["kd"], v["vlim"], v["tlim"], limits, v["flags"])
    py = pr.encode_frame(pr.Frame(pr.MsgType.START, leg, seq, 0, pr.encode_start_payload(p)))
    line = (f"start {leg} {seq} 0 {v['flags']} {v['period']} {_h(v['kp'])} {_h(v['kd'])} {_h(v['vlim'])} "
            f"{_h(v['tlim'])} {v['n']} " + " ".join(f"{_h(lo)} {_h(hi)}" for lo, hi in limits))  # fmt: skip
    cc = codec.frame(line)
    assert cc == py
    back = pr.decode_start_payload(pr.decode_frame(cc).payload)
    dec = json.loads(codec("decode " + py.hex())[3:])["frames"][0]["start"]
    assert (dec["n"], dec["flags"], dec["period_us"]) == (back.n_joints, back.flags, back.sample_period_us)
    assert [float.fromhex(dec[k]) for k in ("kp", "kd", "vlim", "tlim")] == [
        back.kp, back.kd, back.velocity_limit_rad_s, back.torque_limit_nm]  # fmt: skip
    assert [tuple(float.fromhex(x) for x in pair) for pair in dec["limits"]] == list(back.position_limits_rad)


@SETTINGS
@given(leg=u8, seq=u32, ts=u32, kind=st.sampled_from(list(pr.MsgType)), data=st.data())
def test_any_allowed_frame_is_byte_identical(codec, leg, seq, ts, kind, data):
    lengths = sorted(n for n in range(pr.MAX_PAYLOAD + 1) if _py(pr.encode_frame, pr.Frame(kind, 0, 0, 0, bytes(n))))
    payload = data.draw(st.binary(min_size=0, max_size=0) if not lengths else st.sampled_from(lengths).flatmap(
        lambda n: st.binary(min_size=n, max_size=n)))  # fmt: skip
    f = pr.Frame(kind, leg, seq, ts, payload)
    cc = codec.frame(f"frame {int(kind)} {leg} {seq} {ts} {payload.hex() or '-'}")
    assert cc == pr.encode_frame(f)
    got = json.loads(codec("decode " + cc.hex())[3:])["frames"]
    assert [(g["type"], g["leg"], g["seq"], g["ts"], bytes.fromhex(g["payload"])) for g in got] == [
        (int(kind), leg, seq, ts, payload)]  # fmt: skip


@SETTINGS
@given(leg=u8, seq=u32, ts=u32, a=u8, b=u8, expected=u32, s=st.tuples(u8, u32, u32, u32, u8))
def test_replies_are_byte_identical(codec, leg, seq, ts, a, b, expected, s):
    assert codec.frame(f"ack {leg} {seq} {ts} {a} {b}") == pr.encode_frame(
        pr.Frame(pr.MsgType.ACK, leg, seq, ts, struct.pack(pr.ACK_FMT, a, b)))  # fmt: skip
    assert codec.frame(f"nack {leg} {seq} {ts} {a} {expected}") == pr.encode_frame(
        pr.Frame(pr.MsgType.NACK, leg, seq, ts, struct.pack(pr.NACK_FMT, a, expected)))  # fmt: skip
    py = pr.encode_frame(pr.Frame(pr.MsgType.STATUS, leg, seq, ts, struct.pack(pr.STATUS_FMT, *s)))
    assert codec.frame(f"status {leg} {seq} {ts} " + " ".join(map(str, s))) == py
    assert json.loads(codec("decode " + py.hex())[3:])["frames"][0]["status"] == list(s)


damage = st.lists(st.tuples(st.sampled_from(["flip", "drop", "insert", "cut"]), st.integers(0, 10_000), u8),
                  max_size=6)  # fmt: skip


@SETTINGS
@given(frames=st.lists(st.tuples(u8, u32, st.lists(angle.filter(lambda x: abs(x) < 16), min_size=1, max_size=6)),
                       min_size=1, max_size=8),
       ops=damage, noise=st.binary(max_size=20), idle=st.booleans())  # fmt: skip
def test_decoders_agree_on_damaged_streams(codec, frames, ops, noise, idle):
    stream = bytearray(noise)
    for leg, seq, angles in frames:
        stream += pr.encode_targets(leg, seq, seq & 0xFFFF, angles)
        stream += pr.encode_frame(pr.Frame(pr.MsgType.STOP, leg, seq, 0))
    for op, pos, val in ops:
        i = pos % (len(stream) + 1)
        if op == "flip" and i < len(stream):
            stream[i] ^= 1 << (val % 8)
        elif op == "drop" and i < len(stream):
            del stream[i]
        elif op == "insert":
            stream.insert(i, val)
        elif op == "cut":
            stream = stream[:i] if val % 2 else stream[:i] + b"\xa5\x5a" + stream[i:]
    dec = pr.FrameDecoder()
    got = dec.feed(bytes(stream))
    if idle:
        got += dec.idle()
    out = json.loads(codec(("decodeidle " if idle else "decode ") + (bytes(stream).hex() or "-"))[3:])
    assert [(g["type"], g["leg"], g["seq"], g["ts"], bytes.fromhex(g["payload"])) for g in out["frames"]] == [
        (int(f.msg_type), f.leg_id, f.seq, f.timestamp_ms, f.payload) for f in got]  # fmt: skip
    s = dec.stats
    assert out["stats"] == {"frames": s.frames, "crc_errors": s.crc_errors, "header_errors": s.header_errors,
                            "bytes_discarded": s.bytes_discarded, "partial_dropped": s.partial_dropped}
    assert out["pending"] == dec.pending_bytes


wide = st.floats(-1e3, 1e3, allow_nan=False)


def _can_line(msg: can.Message) -> str:
    return f"{msg.arbitration_id:x} {bytes(msg.data).hex()}"


@SETTINGS
@given(motor=st.integers(0, 255), a=wide, v=wide, kp=wide, kd=wide, t=wide)
def test_motion_commands_are_identical_and_cross_decode(codec, motor, a, v, kp, kd, t):
    counter = cg.ClampCounter()
    py = cg.encode_motion(cg.MotionCommand(motor, a, v, kp, kd, t), counter)
    out = codec(f"motion {motor} {_h(a)} {_h(v)} {_h(kp)} {_h(kd)} {_h(t)}").split()
    assert out[0] == "ok" and int(out[1], 16) == py.arbitration_id and bytes.fromhex(out[2]) == bytes(py.data)
    assert int(out[3]) == counter.count  # the same values were clamped
    cc = codec("decmotion " + _can_line(py)).split()
    back = cg.decode_motion(py)
    assert int(cc[1]) == back.motor_id
    assert [float.fromhex(x) for x in cc[2:]] == [back.angle_rad, back.velocity_rad_s, back.kp, back.kd,
                                                  back.torque_nm]  # fmt: skip


@SETTINGS
@given(motor=u8, host=u8, a=wide, v=wide, t=wide, temp=st.floats(-50, 7000), faults=st.integers(0, 0x3F),
       mode=st.sampled_from(list(cg.MotorMode)))  # fmt: skip
def test_feedback_frames_are_identical_and_cross_decode(codec, motor, host, a, v, t, temp, faults, mode):
    py = cg.encode_feedback(cg.MotorFeedback(motor, host, a, v, t, temp, faults, mode))
    out = codec(f"feedback {motor} {host} {_h(a)} {_h(v)} {_h(t)} {_h(temp)} {faults} {int(mode)}").split()
    assert int(out[1], 16) == py.arbitration_id and bytes.fromhex(out[2]) == bytes(py.data)
    cc = codec("decfeedback " + _can_line(py)).split()
    back = cg.decode_feedback(py)
    assert (int(cc[1]), int(cc[2]), int(cc[7]), int(cc[8])) == (back.motor_id, back.host_id, back.faults, back.mode)
    assert [float.fromhex(x) for x in cc[3:7]] == [back.angle_rad, back.velocity_rad_s, back.torque_nm,
                                                   back.temperature_c]  # fmt: skip


@pytest.mark.parametrize(("index", "value"), [
    (cg.PARAM_RUN_MODE, 0), (cg.PARAM_RUN_MODE, 3), (cg.PARAM_CAN_TIMEOUT, 5), (cg.PARAM_CAN_TIMEOUT, 100000),
    (cg.PARAM_LIMIT_TORQUE, 7.25), (cg.PARAM_LIMIT_TORQUE, 0.1), (cg.PARAM_ROTATION, -3), (cg.PARAM_LOC_KP, 30.5),
])  # fmt: skip
def test_param_writes_and_simple_frames(codec, index, value):
    py = cg.encode_write_param(4, 0xFD, index, value)
    assert codec(f"param 4 253 {index} {_h(value)}") == "ok " + _can_line(py)
    out = codec("decparam " + _can_line(py)).split()
    back = cg.decode_write_param(py)
    assert (int(out[1]), int(out[2]), int(out[3]), float.fromhex(out[4])) == (4, 0xFD, index, back.value)
    assert codec("enable 4 253") == "ok " + _can_line(cg.encode_enable(4, 0xFD))
    assert codec("stop 4 253 1") == "ok " + _can_line(cg.encode_stop(4, 0xFD, clear_faults=True))
    assert codec("stop 4 253 0") == "ok " + _can_line(cg.encode_stop(4, 0xFD))
    assert codec("setzero 4 253") == "ok " + _can_line(cg.encode_set_zero(4, 0xFD))


@pytest.mark.parametrize("seconds", [0.0, 0.001, 0.02, 0.03, 0.1, 0.25, 7.777, 1e6])
def test_can_timeout_conversion(codec, seconds):
    assert codec(f"cantimeout {_h(seconds)}") == f"ok {cg.can_timeout_raw(seconds)}"
