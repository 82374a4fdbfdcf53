"""MIT-mode ("mini-cheetah" firmware, CubeMars AK) CAN frames: special frames, command packing, reply decoding.

Why ranges are data, not constants: the fixed-point scaling depends on the motor model and firmware (an AK80-9 maps
its 12-bit torque over ±18 N·m, an AK10-9 over ±65), so every conversion takes a ``MitRanges``. A value encoded with
the wrong range still fits in its bits and silently commands the wrong thing.

Scaling as in the firmware: ``u = int((x - min) * (2^bits - 1) / (max - min))`` (truncation, after clamping) and
``x = u * (max - min) / (2^bits - 1) + min``. With a symmetric range, 0.0 encodes to 0x7FFF (16 bit) / 0x7FF (12 bit).

Command (8 bytes, big-endian bit fields): p 16 | v 12 | kp 12 | kd 12 | tau_ff 12.
Reply (6 bytes used): motor id 8 | p 16 | v 12 | tau 12; an 8-byte CubeMars reply adds temperature (°C) and an error
code, a 7-byte Katz reply adds the bus voltage.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

ENTER_MOTOR_MODE = bytes([0xFF] * 7 + [0xFC])
EXIT_MOTOR_MODE = bytes([0xFF] * 7 + [0xFD])
ZERO_POSITION = bytes([0xFF] * 7 + [0xFE])
SPECIAL_FRAMES = (ENTER_MOTOR_MODE, EXIT_MOTOR_MODE, ZERO_POSITION)

AK_ERRORS = {
    0: "none", 1: "over-temperature", 2: "over-current", 3: "over-voltage", 4: "under-voltage",
    5: "encoder fault", 6: "phase current unbalance",
}  # fmt: skip


@dataclass(frozen=True)
class MitRanges:
    """Per-motor fixed-point ranges. Defaults are Ben Katz's (P ±12.5 rad, V ±65 rad/s, T ±18 N·m).

    ``t_reply`` is the torque range of the reply when it differs from the command's (Katz firmware scales the
    reply over ±(I_MAX + SENSE_BUFFER)·KT·GR); None = the same as ``t_min``/``t_max``.
    """

    p_min: float = -12.5
    p_max: float = 12.5
    v_min: float = -65.0
    v_max: float = 65.0
    kp_min: float = 0.0
    kp_max: float = 500.0
    kd_min: float = 0.0
    kd_max: float = 5.0
    t_min: float = -18.0
    t_max: float = 18.0
    t_reply: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        pairs = {
            "p": (self.p_min, self.p_max), "v": (self.v_min, self.v_max), "kp": (self.kp_min, self.kp_max),
            "kd": (self.kd_min, self.kd_max), "t": (self.t_min, self.t_max), "t_reply": self.t_range_reply,
        }  # fmt: skip
        for name, (lo, hi) in pairs.items():
            for v in (lo, hi):  # the fixed-point scaling divides by hi - lo: only finite numbers make sense
                if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                    raise ValueError(f"MIT range {name}: {v!r} is not a finite number")
            if not lo < hi:
                raise ValueError(f"MIT range {name}: min {lo} must be below max {hi}")

    @property
    def t_range_reply(self) -> tuple[float, float]:
        return self.t_reply if self.t_reply is not None else (self.t_min, self.t_max)

    @classmethod
    def from_dict(cls, d: dict) -> MitRanges:
        """From a config mapping with keys p_min, p_max, v_min, ... (unknown keys are refused)."""
        known = set(cls.__dataclass_fields__)
        bad = set(d) - known
        if bad:
            raise ValueError(f"unknown MIT range keys {sorted(bad)}; known: {sorted(known)}")
        kw = dict(d)
        if kw.get("t_reply") is not None:
            kw["t_reply"] = tuple(kw["t_reply"])
        return cls(**kw)


def float_to_uint(x: float, lo: float, hi: float, bits: int) -> int:
    """Firmware scaling: clamp to [lo, hi], then truncate onto 0 .. 2^bits - 1."""
    x = min(max(float(x), lo), hi)
    return int((x - lo) * ((1 << bits) - 1) / (hi - lo))


def uint_to_float(u: int, lo: float, hi: float, bits: int) -> float:
    return u * (hi - lo) / ((1 << bits) - 1) + lo


@dataclass(frozen=True)
class MitCommand:
    p: float
    v: float
    kp: float
    kd: float
    t_ff: float


@dataclass(frozen=True)
class MitReply:
    motor_id: int
    p: float
    v: float
    tau: float
    temperature: int | None = None  # CubeMars 8-byte reply
    error: int | None = None  # CubeMars error code (AK_ERRORS)
    vbus: float | None = None  # Katz 7-byte reply


def pack_command(p: float, v: float, kp: float, kd: float, t_ff: float, r: MitRanges) -> bytes:
    """The 8-byte command frame; every value is clamped into its range first."""
    pi = float_to_uint(p, r.p_min, r.p_max, 16)
    vi = float_to_uint(v, r.v_min, r.v_max, 12)
    kpi = float_to_uint(kp, r.kp_min, r.kp_max, 12)
    kdi = float_to_uint(kd, r.kd_min, r.kd_max, 12)
    ti = float_to_uint(t_ff, r.t_min, r.t_max, 12)
    return bytes((
        pi >> 8, pi & 0xFF,
        vi >> 4, (vi & 0xF) << 4 | kpi >> 8, kpi & 0xFF,
        kdi >> 4, (kdi & 0xF) << 4 | ti >> 8, ti & 0xFF,
    ))  # fmt: skip


def unpack_command(data: bytes, r: MitRanges) -> MitCommand:
    """Inverse of ``pack_command`` (what the motor firmware does); used by the emulator."""
    if len(data) != 8:
        raise ValueError(f"an MIT command frame has 8 bytes, got {len(data)}")
    pi = data[0] << 8 | data[1]
    vi = data[2] << 4 | data[3] >> 4
    kpi = (data[3] & 0xF) << 8 | data[4]
    kdi = data[5] << 4 | data[6] >> 4
    ti = (data[6] & 0xF) << 8 | data[7]
    return MitCommand(
        p=uint_to_float(pi, r.p_min, r.p_max, 16),
        v=uint_to_float(vi, r.v_min, r.v_max, 12),
        kp=uint_to_float(kpi, r.kp_min, r.kp_max, 12),
        kd=uint_to_float(kdi, r.kd_min, r.kd_max, 12),
        t_ff=uint_to_float(ti, r.t_min, r.t_max, 12),
    )


def pack_reply(
    motor_id: int, p: float, v: float, tau: float, r: MitRanges, temperature: int = 25, error: int = 0
) -> bytes:
    """The 8-byte CubeMars-style reply (id, p, v, tau, temperature, error); used by the emulator."""
    t_lo, t_hi = r.t_range_reply
    pi = float_to_uint(p, r.p_min, r.p_max, 16)
    vi = float_to_uint(v, r.v_min, r.v_max, 12)
    ti = float_to_uint(tau, t_lo, t_hi, 12)
    return bytes((motor_id & 0xFF, pi >> 8, pi & 0xFF, vi >> 4, (vi & 0xF) << 4 | ti >> 8, ti & 0xFF,
                  temperature & 0xFF, error & 0xFF))  # fmt: skip


def unpack_reply(data: bytes, r: MitRanges) -> MitReply:
    """Decode a 6-, 7- (Katz, + vbus) or 8-byte (CubeMars, + temperature, error) reply."""
    if len(data) < 6:
        raise ValueError(f"an MIT reply has at least 6 bytes, got {len(data)}")
    t_lo, t_hi = r.t_range_reply
    pi = data[1] << 8 | data[2]
    vi = data[3] << 4 | data[4] >> 4
    ti = (data[4] & 0xF) << 8 | data[5]
    extra: dict = {}
    if len(data) == 7:
        extra["vbus"] = data[6] * 40.0 / 255.0
    elif len(data) >= 8:
        extra["temperature"] = data[6] - 256 if data[6] > 127 else data[6]
        extra["error"] = data[7]
    return MitReply(
        motor_id=data[0],
        p=uint_to_float(pi, r.p_min, r.p_max, 16),
        v=uint_to_float(vi, r.v_min, r.v_max, 12),
        tau=uint_to_float(ti, t_lo, t_hi, 12),
        **extra,
    )
