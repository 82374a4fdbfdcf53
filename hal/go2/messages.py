"""Go2 ``unitree_go::msg::dds_::LowCmd_`` / ``LowState_`` byte-exact, as they travel through zenoh-bridge-dds.

A zenoh payload is the whole serialized DDS sample: the 4-byte encapsulation header ``00 01 00 00`` (XCDR1, little
endian) and the CDR body; 812 bytes for LowCmd, 1180 for LowState. The SDK CRC, however, is computed over the *C struct
image*, whose offsets differ from CDR: CDR aligns primitives relative to the body and never pads a nested struct to
its own alignment, C does. The two differ only around the first motor: the C image has 2 (LowCmd) / 3 (LowState)
extra pad bytes before motor 0 and 3 after its mode byte instead of 1 / 2, so from there on C offset = CDR offset + 4.

Why the C image is the primary storage: a numpy structured dtype with ``align=True`` *is* the C layout (checked
against the SDK's pack formats: 812 / 1180 bytes, LowCmd motor i at 24 + 36 i, LowState motor i at 80 + 48 i), the CRC
runs on it directly, and CDR <-> C is three byte-slice copies. Every field is a numpy view into one buffer, so a whole
20-motor column is set with one assignment.

Measured on the 2-core test machine (median / p99 µs per message, 2000-5000 iterations, same payloads; numpy
column from ``benchmarks/bench_go2_wire.py``, pycdr2 from the same harness with the pycdr2 IDL of the tests):

    =========================================  ==============  ===============
    per message                                numpy (chosen)  pycdr2 1.0.0
    =========================================  ==============  ===============
    LowCmd new + fill 12 motors + encode + CRC   8.9 / 15.8      110 / 192
    LowCmd reused buffer, fill + encode + CRC    4.0 / 6.2       (n/a)
    LowState decode + CRC check + q/dq/tau/imu   9.2 / 12.9      159 / 898
    =========================================  ==============  ===============

pycdr2 builds and walks Python objects field by field (20 nested structs, arrays as lists) and still needs the C image
for the CRC (CDR -> C copy, CRC, patch the last 4 bytes), so it is 15-30x slower; numpy was chosen. pycdr2 remains
useful as an independent CDR oracle: its serialization of the same IDL equals ours byte for byte (tests).

Decoding validates size, encapsulation header, head bytes and CRC, in that order, and raises a ``FrameError``
subclass naming what was wrong; it never returns a half-valid message.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from unilegs.hal.base import HalError
from unilegs.hal.go2.crc import crc32_struct

CDR_HEADER = b"\x00\x01\x00\x00"  # representation CDR_LE (XCDR1), options 0
LOWCMD_SIZE = 812  # zenoh payload bytes = 4 + 808 CDR body; the C image is also 812
LOWSTATE_SIZE = 1180  # = 4 + 1176 CDR body; the C image is also 1180
HEAD = (0xFE, 0xEF)
LOWLEVEL = 0xFF
HIGHLEVEL = 0xEE
MODE_SERVO = 0x01  # "servo (PMSM)" mode; 0x00 = motor disabled
POS_STOP_F = 2.146e9  # SDK "no position target" sentinel
VEL_STOP_F = 16000.0  # SDK "no velocity target" sentinel
NUM_SLOTS = 20  # motor slots in the IDL
NUM_MOTORS = 12  # used on Go2; slots 12..19 stay zero

GO2_LEGS = ("FR", "FL", "RR", "RL")
GO2_JOINTS = ("hip", "thigh", "calf")
# SDK motor index i = leg * 3 + joint.
GO2_MOTOR_NAMES: tuple[str, ...] = tuple(f"{leg}_{joint}_joint" for leg in GO2_LEGS for joint in GO2_JOINTS)

# ---- C struct images (align=True reproduces the compiler's layout) ------------------------------------------------

MOTOR_CMD_C = np.dtype(
    [("mode", "u1"), ("q", "<f4"), ("dq", "<f4"), ("tau", "<f4"), ("kp", "<f4"), ("kd", "<f4"), ("reserve", "<u4", 3)],
    align=True,
)
BMS_CMD_C = np.dtype([("off", "u1"), ("reserve", "u1", 3)], align=True)
_HEADER_FIELDS = [
    ("head", "u1", 2), ("level_flag", "u1"), ("frame_reserve", "u1"),
    ("sn", "<u4", 2), ("version", "<u4", 2), ("bandwidth", "<u2"),
]  # fmt: skip
LOWCMD_C = np.dtype(
    _HEADER_FIELDS
    + [
        ("motor_cmd", MOTOR_CMD_C, NUM_SLOTS), ("bms_cmd", BMS_CMD_C), ("wireless_remote", "u1", 40),
        ("led", "u1", 12), ("fan", "u1", 2), ("gpio", "u1"), ("reserve", "<u4"), ("crc", "<u4"),
    ],
    align=True,
)  # fmt: skip
IMU_STATE_C = np.dtype(
    [("quaternion", "<f4", 4), ("gyroscope", "<f4", 3), ("accelerometer", "<f4", 3), ("rpy", "<f4", 3),
     ("temperature", "i1")],
    align=True,
)  # fmt: skip
MOTOR_STATE_C = np.dtype(
    [("mode", "u1"), ("q", "<f4"), ("dq", "<f4"), ("ddq", "<f4"), ("tau_est", "<f4"), ("q_raw", "<f4"),
     ("dq_raw", "<f4"), ("ddq_raw", "<f4"), ("temperature", "i1"), ("lost", "<u4"), ("reserve", "<u4", 2)],
    align=True,
)  # fmt: skip
BMS_STATE_C = np.dtype(
    [("version_high", "u1"), ("version_low", "u1"), ("status", "u1"), ("soc", "u1"), ("current", "<i4"),
     ("cycle", "<u2"), ("bq_ntc", "i1", 2), ("mcu_ntc", "i1", 2), ("cell_vol", "<u2", 15)],
    align=True,
)  # fmt: skip
LOWSTATE_C = np.dtype(
    _HEADER_FIELDS
    + [
        ("imu_state", IMU_STATE_C), ("motor_state", MOTOR_STATE_C, NUM_SLOTS), ("bms_state", BMS_STATE_C),
        ("foot_force", "<i2", 4), ("foot_force_est", "<i2", 4), ("tick", "<u4"), ("wireless_remote", "u1", 40),
        ("bit_flag", "u1"), ("adc_reel", "<f4"), ("temperature_ntc1", "i1"), ("temperature_ntc2", "i1"),
        ("power_v", "<f4"), ("power_a", "<f4"), ("fan_frequency", "<u2", 4), ("reserve", "<u4"), ("crc", "<u4"),
    ],
    align=True,
)  # fmt: skip
assert LOWCMD_C.itemsize == LOWCMD_SIZE and LOWSTATE_C.itemsize == LOWSTATE_SIZE
# C offsets read without the structured view (it costs microseconds to build, per received frame)
_LOWSTATE_FIELDS: Mapping[str, Any] = LOWSTATE_C.fields or {}  # a structured dtype's fields: never None
_LOWCMD_FIELDS: Mapping[str, Any] = LOWCMD_C.fields or {}
_TICK_OFFSET = _LOWSTATE_FIELDS["tick"][1]  # 1100
_FOOT_FORCE_OFFSET = _LOWSTATE_FIELDS["foot_force"][1]  # 1084
assert _LOWCMD_FIELDS["crc"][1] == LOWCMD_SIZE - 4 and _LOWSTATE_FIELDS["crc"][1] == LOWSTATE_SIZE - 4

# ---- CDR <-> C (body offsets: LowCmd motor_cmd[0].mode at 22, LowState motor_state[0].mode at 77) ---------------

_Z1, _Z2, _Z3 = b"\x00", b"\x00\x00", b"\x00\x00\x00"


def lowcmd_c_to_cdr(c: bytes | bytearray | memoryview) -> bytes:
    """C image (812) -> zenoh payload (812): header + C[0:22] + mode0 + 1 pad + C[28:812]."""
    return b"".join((CDR_HEADER, c[0:22], c[24:25], _Z1, c[28:812]))


def lowcmd_cdr_to_c(p: bytes | bytearray | memoryview) -> bytearray:
    """Zenoh payload (812) -> C image (812), with the C-only pad bytes zero (as the SDK's zero-initialised struct)."""
    return bytearray(b"".join((p[4:26], _Z2, p[26:27], _Z3, p[28:812])))


def lowstate_c_to_cdr(c: bytes | bytearray | memoryview) -> bytes:
    """C image (1180) -> zenoh payload (1180): header + C[0:77] + mode0 + 2 pad + C[84:1180]."""
    return b"".join((CDR_HEADER, c[0:77], c[80:81], _Z2, c[84:1180]))


def lowstate_cdr_to_c(p: bytes | bytearray | memoryview) -> bytearray:
    """Zenoh payload (1180) -> C image (1180)."""
    return bytearray(b"".join((p[4:81], _Z3, p[81:82], _Z3, p[84:1180])))


# ---- errors -------------------------------------------------------------------------------------------------------


class FrameError(HalError):
    """A received frame is not a valid message; ``reason`` is one of "size", "header", "head", "crc"."""

    reason = "frame"


class FrameSizeError(FrameError):
    reason = "size"


class FrameHeaderError(FrameError):
    reason = "header"


class FrameHeadError(FrameError):
    reason = "head"


class FrameCrcError(FrameError):
    reason = "crc"


def _validate(payload: bytes | bytearray | memoryview, size: int, kind: str) -> None:
    if len(payload) != size:
        raise FrameSizeError(f"bad size: {kind} payload is {len(payload)} bytes, expected {size}")
    if payload[0:4] != CDR_HEADER:
        raise FrameHeaderError(
            f"bad header: {kind} encapsulation header is {bytes(payload[0:4]).hex(' ')}, expected 00 01 00 00 (CDR_LE)"
        )
    if (payload[4], payload[5]) != HEAD:
        raise FrameHeadError(f"bad head: {kind} head bytes are {payload[4]:02X} {payload[5]:02X}, expected FE EF")


_U32 = struct.Struct("<I")


def _check_crc(c: bytearray, kind: str) -> None:
    want = crc32_struct(c)
    got = _U32.unpack_from(c, len(c) - 4)[0]  # the crc is the struct's last word
    if got != want:
        raise FrameCrcError(f"bad crc: {kind} carries crc 0x{got:08X}, computed 0x{want:08X}")


# ---- the remote ---------------------------------------------------------------------------------------------------

KEY_BITS = {
    "R1": 0, "L1": 1, "start": 2, "select": 3, "R2": 4, "L2": 5, "F1": 6, "F2": 7,
    "A": 8, "B": 9, "X": 10, "Y": 11, "up": 12, "right": 13, "down": 14, "left": 15,
}  # fmt: skip
_REMOTE = struct.Struct("<2xH5f16x")  # keys @2, lx @4, rx @8, ry @12, L2 analog @16, ly @20, idle 24..39


@dataclass
class Remote:
    """The wireless remote carried in ``wireless_remote[40]``: 16 key bits and the sticks (each in [-1, 1]).

    The bytes hold head[2] and idle[16] too; they carry nothing we use and are written as zero.
    """

    keys: int = 0
    lx: float = 0.0
    rx: float = 0.0
    ry: float = 0.0
    ly: float = 0.0
    l2: float = 0.0  # L2 analog; unused by the references

    @classmethod
    def from_bytes(cls, data: bytes | bytearray | memoryview | np.ndarray) -> Remote:
        keys, lx, rx, ry, l2, ly = _REMOTE.unpack(bytes(data))
        return cls(keys=keys, lx=lx, rx=rx, ry=ry, ly=ly, l2=l2)

    def to_bytes(self) -> bytes:
        return _REMOTE.pack(self.keys & 0xFFFF, self.lx, self.rx, self.ry, self.l2, self.ly)

    @classmethod
    def pressing(cls, *names: str, **sticks: float) -> Remote:
        """A remote with the named keys held, e.g. ``Remote.pressing("L2", "B", ly=0.5)`` (for scripted emulation)."""
        return cls(keys=sum(1 << KEY_BITS[n] for n in names), **sticks)

    def pressed(self, name: str) -> bool:
        return bool(self.keys >> KEY_BITS[name] & 1)

    @property
    def buttons(self) -> dict[str, bool]:
        return {name: bool(self.keys >> bit & 1) for name, bit in KEY_BITS.items()}

    def velocity_command(self) -> tuple[float, float, float]:
        """(vx, vy, wz) in stick units: forward = ly, left = -lx, yaw left = -rx (the references' convention)."""
        return (self.ly, -self.lx, -self.rx)


# ---- messages -----------------------------------------------------------------------------------------------------


# Whole-motor float views: every motor struct is a run of 32-bit words (C image), so the 20 motors are a (20, words)
# float32 matrix and one fancy-indexed read or write moves a whole command / state. Word 0 holds the mode byte and
# its padding: never write that column as a float.
LOWCMD_MOTOR_WORDS = 9  # 36 bytes from C offset 24
LOWCMD_COLS = {"q": 1, "dq": 2, "tau": 3, "kp": 4, "kd": 5}
LOWSTATE_MOTOR_WORDS = 12  # 48 bytes from C offset 80
LOWSTATE_COLS = {"q": 1, "dq": 2, "ddq": 3, "tau_est": 4, "q_raw": 5, "dq_raw": 6, "ddq_raw": 7}


class _lazy:
    """Like ``functools.cached_property`` without its per-access lock (Python 3.11): ~3 µs saved per view, and a
    decode touches several. A non-data descriptor: after the first access the instance attribute shadows it."""

    def __init__(self, fn: Callable[[Any], Any]) -> None:
        self.fn, self.name = fn, fn.__name__

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: Any, owner: type | None = None) -> Any:
        if obj is None:
            return self
        value = obj.__dict__[self.name] = self.fn(obj)
        return value


def _motor_view(field: str) -> _lazy:
    """A (20,) view of one per-motor field, in SDK slot order."""
    return _lazy(lambda self: self._arr[self._motor_field][0][field])


def _imu_view(field: str) -> _lazy:
    return _lazy(lambda self: self._arr["imu_state"][0][field])


class _Message:
    """One C struct image in a numpy buffer; subclasses name the views (created on first use: decoding is hot)."""

    _dtype: np.dtype
    _size: int

    def __init__(self, image: bytearray | None = None) -> None:
        self._image = bytearray(self._size) if image is None else image

    @_lazy
    def _arr(self) -> np.ndarray:
        """The (1,) structured view; built on first use only: decoding (crc, tick, floats) does not need it."""
        return np.frombuffer(self._image, dtype=self._dtype, count=1)

    @_lazy
    def rec(self) -> np.void:
        """Structured access to every field, e.g. ``msg.rec["bms_cmd"]["off"]`` (a view: assignable)."""
        return self._arr[0]

    @property
    def c_image(self) -> bytes:
        """The C struct image the SDK CRC covers (crc word included, as it is now)."""
        return bytes(self._image)

    def crc(self) -> int:
        return crc32_struct(self._image)

    def _seal(self) -> None:
        _U32.pack_into(self._image, self._size - 4, crc32_struct(self._image))

    @_lazy
    def wireless_remote(self) -> np.ndarray:
        return self._arr["wireless_remote"][0]

    @property
    def remote(self) -> Remote:
        return Remote.from_bytes(self.wireless_remote)

    @remote.setter
    def remote(self, value: Remote) -> None:
        self.wireless_remote[:] = np.frombuffer(value.to_bytes(), dtype=np.uint8)


class LowCmd(_Message):
    """``unitree_go LowCmd_``. Per-motor fields are (20,) views in SDK slot order; assign into them."""

    _dtype, _size, _motor_field = LOWCMD_C, LOWCMD_SIZE, "motor_cmd"

    mode = _motor_view("mode")
    q = _motor_view("q")
    dq = _motor_view("dq")
    tau = _motor_view("tau")
    kp = _motor_view("kp")
    kd = _motor_view("kd")

    @_lazy
    def motor_floats(self) -> np.ndarray:
        """(20, 9) float32 view of motor_cmd, columns ``LOWCMD_COLS``; column 0 is the mode byte: do not write it."""
        return np.frombuffer(self._image, dtype="<f4", count=20 * LOWCMD_MOTOR_WORDS, offset=24).reshape(20, -1)

    @classmethod
    def go2(cls) -> LowCmd:
        """Every Go2 command starts from this: head FE EF, LOWLEVEL, servo mode on the 12 legs, slots 12..19 zero."""
        cmd = cls()
        cmd._arr["head"] = HEAD
        cmd._arr["level_flag"] = LOWLEVEL
        cmd.mode[:NUM_MOTORS] = MODE_SERVO
        return cmd

    def encode(self) -> bytes:
        """Set the CRC and return the 812-byte zenoh payload."""
        self._seal()
        return lowcmd_c_to_cdr(self._image)

    @classmethod
    def decode(cls, payload: bytes | bytearray | memoryview) -> LowCmd:
        _validate(payload, LOWCMD_SIZE, "LowCmd")
        c = lowcmd_cdr_to_c(payload)
        _check_crc(c, "LowCmd")
        return cls(c)


class LowState(_Message):
    """``unitree_go LowState_``. Per-motor fields are (20,) views in SDK slot order."""

    _dtype, _size, _motor_field = LOWSTATE_C, LOWSTATE_SIZE, "motor_state"

    mode = _motor_view("mode")
    q = _motor_view("q")
    dq = _motor_view("dq")
    ddq = _motor_view("ddq")
    tau_est = _motor_view("tau_est")
    quaternion = _imu_view("quaternion")  # (w, x, y, z)
    gyroscope = _imu_view("gyroscope")
    accelerometer = _imu_view("accelerometer")
    rpy = _imu_view("rpy")
    foot_force = _lazy(lambda self: np.frombuffer(self._image, dtype="<i2", count=4, offset=_FOOT_FORCE_OFFSET))

    @_lazy
    def motor_floats(self) -> np.ndarray:
        """(20, 12) float32 view of motor_state, columns ``LOWSTATE_COLS``; column 0 is the mode byte."""
        return np.frombuffer(self._image, dtype="<f4", count=20 * LOWSTATE_MOTOR_WORDS, offset=80).reshape(20, -1)

    @_lazy
    def imu_floats(self) -> np.ndarray:
        """(13,) float32 view: quaternion (w, x, y, z) 0:4, gyroscope 4:7, accelerometer 7:10, rpy 10:13."""
        return np.frombuffer(self._image, dtype="<f4", count=13, offset=24)

    @classmethod
    def go2(cls) -> LowState:
        """An empty robot-side frame: head FE EF, LOWLEVEL, identity quaternion."""
        st = cls()
        st._arr["head"] = HEAD
        st._arr["level_flag"] = LOWLEVEL
        st.quaternion[0] = 1.0
        return st

    @property
    def tick(self) -> int:
        return _U32.unpack_from(self._image, _TICK_OFFSET)[0]

    @tick.setter
    def tick(self, value: int) -> None:
        _U32.pack_into(self._image, _TICK_OFFSET, value & 0xFFFFFFFF)

    def encode(self) -> bytes:
        """Set the CRC and return the 1180-byte zenoh payload (what the robot, or an emulator, publishes)."""
        self._seal()
        return lowstate_c_to_cdr(self._image)

    @classmethod
    def decode(cls, payload: bytes | bytearray | memoryview) -> LowState:
        _validate(payload, LOWSTATE_SIZE, "LowState")
        c = lowstate_cdr_to_c(payload)
        _check_crc(c, "LowState")
        return cls(c)
