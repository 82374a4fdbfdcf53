"""Go2 LowCmd / LowState wire format: byte offsets, sizes, CRC vectors, round trips, rejected frames, the remote."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from unilegs.hal.base import HalError
from unilegs.hal.go2.crc import CRC_LOWCMD_INIT, CRC_LOWCMD_ZERO, crc32_reference, crc32_struct, crc32_words
from unilegs.hal.go2.messages import (
    GO2_MOTOR_NAMES,
    LOWCMD_SIZE,
    LOWSTATE_SIZE,
    POS_STOP_F,
    VEL_STOP_F,
    FrameCrcError,
    FrameError,
    FrameHeaderError,
    FrameHeadError,
    FrameSizeError,
    LowCmd,
    LowState,
    Remote,
)

F32 = struct.Struct("<f")


def f32_at(buf: bytes, off: int) -> float:
    return F32.unpack_from(buf, off)[0]


def u32_at(buf: bytes, off: int) -> int:
    return struct.unpack_from("<I", buf, off)[0]


def init_lowcmd() -> LowCmd:
    """The SDK's InitLowCmd: head FE EF, LOWLEVEL, all 20 slots mode 1 with the stop sentinels."""
    cmd = LowCmd()
    cmd.rec["head"] = (0xFE, 0xEF)
    cmd.rec["level_flag"] = 0xFF
    cmd.mode[:] = 1
    cmd.q[:] = POS_STOP_F
    cmd.dq[:] = VEL_STOP_F
    return cmd


# ---- CRC ------------------------------------------------------------------------------------------------------------


def test_crc_vectors():
    assert crc32_struct(LowCmd().c_image) == CRC_LOWCMD_ZERO == 0x4B5A4880
    assert crc32_struct(init_lowcmd().c_image) == CRC_LOWCMD_INIT == 0x06E577CD
    # The oracle (the SDK's bit loop) agrees on both, over exactly words 0..201 (bytes 0..807).
    assert crc32_reference(LowCmd().c_image[:808]) == 0x4B5A4880
    assert crc32_reference(init_lowcmd().c_image[:808]) == 0x06E577CD


def test_crc_fast_equals_sdk_bit_loop_on_random_data():
    rng = np.random.default_rng(0)
    for n in (4, 8, 64, 808, 1176):
        data = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        assert crc32_words(data) == crc32_reference(data)
    with pytest.raises(ValueError):
        crc32_words(b"\x00" * 6)


def test_crc_excludes_only_the_last_word():
    img = bytearray(init_lowcmd().c_image)
    base = crc32_struct(img)
    img[808:812] = b"\x12\x34\x56\x78"  # the crc word itself is not covered
    assert crc32_struct(img) == base
    img[807] ^= 0x01  # the last covered byte (reserve)
    assert crc32_struct(img) != base


def test_init_lowcmd_payload_matches_the_sdk_serialisation():
    payload = init_lowcmd().encode()
    assert len(payload) == 812
    assert payload[:12].hex() == "00010000feefff0000000000"
    assert payload[-4:].hex() == "cd77e506"  # 0x06E577CD little-endian at body offset 804


# ---- LowCmd layout ---------------------------------------------------------------------------------------------------


def test_lowcmd_cdr_offsets_by_hand():
    cmd = LowCmd.go2()
    cmd.rec["bandwidth"] = 0x1234
    cmd.q[0], cmd.kp[0] = 0.5, 20.0
    cmd.q[1], cmd.dq[1], cmd.tau[1], cmd.kp[1], cmd.kd[1] = 1.0, 2.0, 3.0, 4.0, 5.0
    cmd.kd[19] = 7.0
    cmd.rec["motor_cmd"][19]["reserve"] = (0xAAAAAAAA, 0xBBBBBBBB, 0xCCCCCCCC)
    cmd.rec["bms_cmd"]["off"] = 0xA5
    cmd.wireless_remote[:] = np.arange(40)
    cmd.rec["led"] = np.arange(100, 112)
    cmd.rec["fan"] = (9, 8)
    cmd.rec["gpio"] = 0x5A
    cmd.rec["reserve"] = 0xDEADBEEF
    p = cmd.encode()
    b = 4  # CDR body starts after the encapsulation header
    assert len(p) == LOWCMD_SIZE == 812
    assert p[0:4] == b"\x00\x01\x00\x00"
    assert p[b + 0 : b + 4] == bytes([0xFE, 0xEF, 0xFF, 0x00])  # head, level_flag, frame_reserve
    assert p[b + 20 : b + 22] == b"\x34\x12"  # bandwidth u16 @20
    assert p[b + 22] == 1 and p[b + 23] == 0  # motor 0 mode @22, one pad byte
    assert f32_at(p, b + 24) == 0.5 and f32_at(p, b + 36) == 20.0  # motor 0 q @24, kp @36
    assert p[b + 20 + 36] == 1 and p[b + 57 : b + 60] == b"\x00\x00\x00"  # motor 1 mode @56 + 3 pad
    assert [f32_at(p, b + o + 36) for o in (24, 28, 32, 36, 40)] == [1.0, 2.0, 3.0, 4.0, 5.0]  # motor 1 q..kd @60..76
    assert p[b + 20 + 36 * 12] == 0  # slot 12 mode (@452) stays 0 on Go2
    assert p[b + 20 + 36 * 11] == 1  # slot 11 (RL calf, @416) is servo mode
    assert f32_at(p, b + 40 + 36 * 19) == 7.0  # motor 19 kd @724
    assert u32_at(p, b + 44 + 36 * 19) == 0xAAAAAAAA and u32_at(p, b + 52 + 36 * 19) == 0xCCCCCCCC  # reserve @728..739
    assert p[b + 740] == 0xA5  # bms_cmd.off
    assert p[b + 744 : b + 784] == bytes(range(40))  # wireless_remote
    assert p[b + 784 : b + 796] == bytes(range(100, 112))  # led
    assert p[b + 796 : b + 798] == b"\x09\x08"  # fan
    assert p[b + 798] == 0x5A and p[b + 799] == 0  # gpio + pad
    assert u32_at(p, b + 800) == 0xDEADBEEF  # reserve
    assert u32_at(p, b + 804) == cmd.crc() == crc32_reference(cmd.c_image[:808])  # crc


def test_lowcmd_c_image_matches_the_sdk_pack_format():
    cmd = LowCmd.go2()
    rng = np.random.default_rng(1)
    vals = rng.standard_normal((20, 5)).astype(np.float32)
    cmd.q[:], cmd.dq[:], cmd.tau[:], cmd.kp[:], cmd.kd[:] = vals.T
    cmd.rec["gpio"] = 3
    cmd.encode()
    motors = []
    for i in range(20):
        motors += [1 if i < 12 else 0, *map(float, vals[i]), 0, 0, 0]
    tail = [0] * 4 + [0] * 40 + [0] * 12 + [0, 0] + [3]  # bms(4B), remote, led, fan, gpio
    fmt = "<4B4IH2x" + "B3x5f3I" * 20 + "4B" + "55Bx2I"
    packed = struct.pack(fmt, 0xFE, 0xEF, 0xFF, 0, 0, 0, 0, 0, 0, *motors, *tail, 0, cmd.crc())
    assert len(packed) == 812 and cmd.c_image == packed


def test_lowcmd_round_trip():
    cmd = LowCmd.go2()
    cmd.q[:12] = np.linspace(-1, 1, 12)
    cmd.kp[:12] = 20.0
    cmd.kd[:12] = 0.5
    payload = cmd.encode()
    back = LowCmd.decode(payload)
    assert back.c_image == cmd.c_image
    np.testing.assert_array_equal(back.q[:12], np.linspace(-1, 1, 12).astype(np.float32))
    assert back.encode() == payload
    assert list(back.mode) == [1] * 12 + [0] * 8


# ---- LowState layout -------------------------------------------------------------------------------------------------


def filled_lowstate() -> LowState:
    st = LowState.go2()
    st.quaternion[:] = (0.9, 0.1, 0.2, 0.3)
    st.gyroscope[:] = (1.0, 2.0, 3.0)
    st.accelerometer[:] = (0.0, 0.0, 9.81)
    st.rpy[:] = (0.01, 0.02, 0.03)
    st.rec["imu_state"]["temperature"] = -5
    for i in range(20):
        ms = st.rec["motor_state"][i]
        ms["mode"] = 1 if i < 12 else 0
        ms["q"], ms["dq"], ms["tau_est"] = 0.1 * i, -0.5 * i, 0.25 * i
        ms["temperature"], ms["lost"] = 30 + i, i
    st.rec["bms_state"]["soc"] = 87
    st.rec["bms_state"]["current"] = -1234
    st.rec["bms_state"]["cycle"] = 42
    st.rec["bms_state"]["cell_vol"] = np.arange(3000, 3015)
    st.foot_force[:] = (10, 50, -3, 200)
    st.rec["foot_force_est"] = (1, 2, 3, 4)
    st.tick = 987654
    st.remote = Remote.pressing("A", ly=0.5)
    st.rec["bit_flag"] = 0x11
    st.rec["adc_reel"] = 1.5
    st.rec["temperature_ntc1"], st.rec["temperature_ntc2"] = -3, 44
    st.rec["power_v"], st.rec["power_a"] = 25.5, -2.25
    st.rec["fan_frequency"] = (100, 200, 300, 400)
    st.rec["reserve"] = 77
    return st


def test_lowstate_cdr_offsets_by_hand():
    st = filled_lowstate()
    p = st.encode()
    b = 4
    assert len(p) == LOWSTATE_SIZE == 1180
    assert p[0:4] == b"\x00\x01\x00\x00" and p[b : b + 3] == bytes([0xFE, 0xEF, 0xFF])
    assert [f32_at(p, b + 24 + 4 * k) for k in range(4)] == pytest.approx([0.9, 0.1, 0.2, 0.3])  # quaternion @24
    assert [f32_at(p, b + 40 + 4 * k) for k in range(3)] == [1.0, 2.0, 3.0]  # gyroscope @40
    assert f32_at(p, b + 52 + 8) == pytest.approx(9.81)  # accelerometer z @60
    assert f32_at(p, b + 64 + 8) == pytest.approx(0.03)  # rpy yaw @72
    assert struct.unpack_from("<b", p, b + 76)[0] == -5  # imu temperature @76
    assert p[b + 77] == 1 and p[b + 78 : b + 80] == b"\x00\x00"  # motor 0 mode @77 + 2 pad
    for i in (1, 5, 11):
        o = b + 48 * i
        assert p[o + 76] == 1  # mode @76+48i
        assert f32_at(p, o + 80) == pytest.approx(0.1 * i)  # q @80+48i
        assert f32_at(p, o + 84) == pytest.approx(-0.5 * i)  # dq @84+48i
        assert f32_at(p, o + 92) == pytest.approx(0.25 * i)  # tau_est @92+48i
        assert p[o + 108] == 30 + i  # temperature @108+48i
        assert u32_at(p, o + 112) == i  # lost @112+48i
    assert p[b + 76 + 48 * 12] == 0  # slot 12 mode
    assert p[b + 1039] == 87  # bms soc
    assert struct.unpack_from("<i", p, b + 1040)[0] == -1234  # bms current
    assert struct.unpack_from("<H", p, b + 1044)[0] == 42  # bms cycle
    assert struct.unpack_from("<15H", p, b + 1050) == tuple(range(3000, 3015))  # cell_vol
    assert struct.unpack_from("<4h", p, b + 1080) == (10, 50, -3, 200)  # foot_force
    assert struct.unpack_from("<4h", p, b + 1088) == (1, 2, 3, 4)  # foot_force_est
    assert u32_at(p, b + 1096) == 987654  # tick
    assert p[b + 1102 : b + 1104] == b"\x00\x01"  # remote keys: A = bit 8
    assert f32_at(p, b + 1100 + 20) == 0.5  # remote ly @20
    assert p[b + 1140] == 0x11  # bit_flag
    assert f32_at(p, b + 1144) == 1.5  # adc_reel
    assert struct.unpack_from("<2b", p, b + 1148) == (-3, 44)  # ntc1, ntc2
    assert f32_at(p, b + 1152) == 25.5 and f32_at(p, b + 1156) == -2.25  # power_v, power_a
    assert struct.unpack_from("<4H", p, b + 1160) == (100, 200, 300, 400)  # fan_frequency
    assert u32_at(p, b + 1168) == 77  # reserve
    assert u32_at(p, b + 1172) == st.crc() == crc32_reference(st.c_image[:1176])  # crc


def test_lowstate_c_image_matches_the_sdk_pack_format():
    st = filled_lowstate()
    st.encode()
    c = st.c_image
    fmt = "<4B4IH2x" + "13fb3x" + "B3x7fb3x3I" * 20 + "4BiH4b15H" + "8hI41B3xf2b2x2f4h2I"
    fields = struct.unpack(fmt, c)
    assert struct.calcsize(fmt) == 1180
    assert fields[:3] == (0xFE, 0xEF, 0xFF)
    assert fields[9:13] == pytest.approx((0.9, 0.1, 0.2, 0.3))  # quaternion after 4B 4I H
    motor5 = fields[23 + 12 * 5 : 23 + 12 * 6]  # mode, 7 f, temperature, lost, 2 reserve
    assert motor5[0] == 1 and motor5[1] == pytest.approx(0.5) and motor5[8] == 35 and motor5[9] == 5
    assert fields[-1] == st.crc()


def test_lowstate_round_trip_and_views():
    st = filled_lowstate()
    payload = st.encode()
    back = LowState.decode(payload)
    assert back.c_image == st.c_image and back.encode() == payload
    assert back.tick == 987654
    np.testing.assert_allclose(back.q[:12], 0.1 * np.arange(12), rtol=1e-6)
    np.testing.assert_allclose(back.quaternion, (0.9, 0.1, 0.2, 0.3), rtol=1e-6)
    assert list(back.foot_force) == [10, 50, -3, 200]
    assert back.remote == Remote.pressing("A", ly=0.5)


def test_motor_float_views_alias_the_named_fields():
    cmd = LowCmd.go2()
    cmd.motor_floats[7, 1:6] = (1.0, 2.0, 3.0, 4.0, 5.0)  # q, dq, tau, kp, kd of slot 7
    assert (cmd.q[7], cmd.dq[7], cmd.tau[7], cmd.kp[7], cmd.kd[7]) == (1.0, 2.0, 3.0, 4.0, 5.0)
    assert cmd.mode[7] == 1 and cmd.mode[8] == 1  # the mode bytes are untouched
    st = filled_lowstate()
    np.testing.assert_array_equal(st.motor_floats[:, 1], st.q)
    np.testing.assert_array_equal(st.motor_floats[:, 4], st.tau_est)
    np.testing.assert_array_equal(st.imu_floats[0:4], st.quaternion)
    np.testing.assert_array_equal(st.imu_floats[7:10], st.accelerometer)


# ---- rejected frames -------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("cls,size", [(LowCmd, 812), (LowState, 1180)])
def test_every_bad_frame_is_rejected_with_its_reason(cls, size):
    good = bytearray(cls.go2().encode())
    cls.decode(bytes(good))  # sanity: the good one passes

    def expect(err_cls, frame, text):
        with pytest.raises(err_cls, match=text) as e:
            cls.decode(bytes(frame))
        assert isinstance(e.value, FrameError) and isinstance(e.value, HalError)
        assert e.value.reason == err_cls.reason

    expect(FrameSizeError, good[:-1], f"bad size.*{size - 1} bytes, expected {size}")
    expect(FrameSizeError, good + b"\x00", "bad size")
    expect(FrameSizeError, b"", "bad size")
    expect(FrameHeaderError, b"\x00\x00\x00\x00" + good[4:], "bad header.*00 00 00 00")  # big-endian CDR
    expect(FrameHeaderError, b"\x00\x01\x00\x01" + good[4:], "bad header")  # options set
    expect(FrameHeadError, good[:4] + b"\xfe\xee" + good[6:], "bad head.*FE EE")
    flipped = bytearray(good)
    flipped[4 + 30] ^= 0x40  # one bit of motor 0
    expect(FrameCrcError, flipped, "bad crc")
    wrong_crc = bytearray(good)
    wrong_crc[-1] ^= 0xFF
    expect(FrameCrcError, wrong_crc, "bad crc")
    # Checks run in order: a short frame with a bad header is reported as a size problem.
    expect(FrameSizeError, b"\x00\x00\x00\x00" + good[4:-2], "bad size")


# ---- remote and names ------------------------------------------------------------------------------------------------


def test_remote_layout_and_round_trip():
    r = Remote.pressing("L2", "B", lx=0.25, rx=-0.5, ry=0.75, ly=-1.0)
    data = r.to_bytes()
    assert len(data) == 40
    assert data[0:2] == b"\x00\x00"
    assert data[2:4] == bytes([0x20, 0x02])  # L2 = bit 5 (byte 2), B = bit 9 (byte 3 bit 1)
    assert struct.unpack_from("<f", data, 4)[0] == 0.25  # lx
    assert struct.unpack_from("<f", data, 8)[0] == -0.5  # rx
    assert struct.unpack_from("<f", data, 12)[0] == 0.75  # ry
    assert struct.unpack_from("<f", data, 20)[0] == -1.0  # ly
    assert data[24:] == bytes(16)
    back = Remote.from_bytes(data)
    assert back == r and back.pressed("L2") and back.pressed("B") and not back.pressed("A")
    assert [k for k, v in back.buttons.items() if v] == ["L2", "B"]
    assert back.velocity_command() == (-1.0, -0.25, 0.5)  # (ly, -lx, -rx)
    assert Remote.from_bytes(bytes([0, 0, 0xFF, 0xFF]) + bytes(36)).keys == 0xFFFF


def test_motor_names_in_sdk_order():
    assert len(GO2_MOTOR_NAMES) == 12
    assert GO2_MOTOR_NAMES[:4] == ("FR_hip_joint", "FR_thigh_joint", "FR_calf_joint", "FL_hip_joint")
    assert GO2_MOTOR_NAMES[6] == "RR_hip_joint" and GO2_MOTOR_NAMES[11] == "RL_calf_joint"


def test_pycdr2_serialises_the_same_bytes():
    """An independent CDR serializer (pycdr2) of the same IDL produces exactly our payloads."""
    pytest.importorskip("pycdr2")
    from dataclasses import field, make_dataclass

    from pycdr2 import IdlStruct
    from pycdr2.annotations import final
    from pycdr2.types import array, float32, int8, int16, int32, uint8, uint16, uint32

    def idl(name, spec):
        fields = []
        for fname, typ, default in spec:
            fields.append((fname, typ, field(default_factory=default) if callable(default) else field(default=default)))
        return final(make_dataclass(name, fields, bases=(IdlStruct,), namespace={}, eq=False))

    def zeros(n, v=0):
        return lambda: [v] * n

    head = [
        ("head", array[uint8, 2], zeros(2)),
        ("level_flag", uint8, 0),
        ("frame_reserve", uint8, 0),
        ("sn", array[uint32, 2], zeros(2)),
        ("version", array[uint32, 2], zeros(2)),
        ("bandwidth", uint16, 0),
    ]
    MotorCmd_ = idl(
        "MotorCmd_",
        [("mode", uint8, 0)]
        + [(f, float32, 0.0) for f in ("q", "dq", "tau", "kp", "kd")]
        + [("reserve", array[uint32, 3], zeros(3))],
    )
    BmsCmd_ = idl("BmsCmd_", [("off", uint8, 0), ("reserve", array[uint8, 3], zeros(3))])
    LowCmd_ = idl(
        "LowCmd_",
        head
        + [
            ("motor_cmd", array[MotorCmd_, 20], lambda: [MotorCmd_() for _ in range(20)]),
            ("bms_cmd", BmsCmd_, BmsCmd_),
            ("wireless_remote", array[uint8, 40], zeros(40)),
            ("led", array[uint8, 12], zeros(12)),
            ("fan", array[uint8, 2], zeros(2)),
            ("gpio", uint8, 0),
            ("reserve", uint32, 0),
            ("crc", uint32, 0),
        ],
    )
    IMU_ = idl(
        "IMUState_",
        [
            (f, array[float32, k], zeros(k, 0.0))
            for f, k in (("quaternion", 4), ("gyroscope", 3), ("accelerometer", 3), ("rpy", 3))
        ]
        + [("temperature", int8, 0)],
    )
    MotorState_ = idl(
        "MotorState_",
        [("mode", uint8, 0)]
        + [(f, float32, 0.0) for f in ("q", "dq", "ddq", "tau_est", "q_raw", "dq_raw", "ddq_raw")]
        + [("temperature", int8, 0), ("lost", uint32, 0), ("reserve", array[uint32, 2], zeros(2))],
    )
    Bms_ = idl(
        "BmsState_",
        [(f, uint8, 0) for f in ("version_high", "version_low", "status", "soc")]
        + [
            ("current", int32, 0),
            ("cycle", uint16, 0),
            ("bq_ntc", array[int8, 2], zeros(2)),
            ("mcu_ntc", array[int8, 2], zeros(2)),
            ("cell_vol", array[uint16, 15], zeros(15)),
        ],
    )
    LowState_ = idl("LowState_", head + [
        ("imu_state", IMU_, IMU_), ("motor_state", array[MotorState_, 20], lambda: [MotorState_() for _ in range(20)]),
        ("bms_state", Bms_, Bms_), ("foot_force", array[int16, 4], zeros(4)),
        ("foot_force_est", array[int16, 4], zeros(4)),
        ("tick", uint32, 0), ("wireless_remote", array[uint8, 40], zeros(40)), ("bit_flag", uint8, 0),
        ("adc_reel", float32, 0.0), ("temperature_ntc1", int8, 0), ("temperature_ntc2", int8, 0),
        ("power_v", float32, 0.0), ("power_a", float32, 0.0), ("fan_frequency", array[uint16, 4], zeros(4)),
        ("reserve", uint32, 0), ("crc", uint32, 0)])  # fmt: skip

    ours = init_lowcmd()
    ours.kp[3], ours.rec["bandwidth"], ours.rec["gpio"] = 33.0, 0x0102, 7
    p = LowCmd_(head=[0xFE, 0xEF], level_flag=0xFF, bandwidth=0x0102, gpio=7, crc=0)
    p.motor_cmd = [MotorCmd_(mode=1, q=POS_STOP_F, dq=VEL_STOP_F, kp=33.0 if i == 3 else 0.0) for i in range(20)]
    payload = ours.encode()
    p.crc = ours.crc()
    assert p.serialize() == payload

    st = filled_lowstate()
    payload = st.encode()
    d = LowState_.deserialize(payload)  # pycdr2 reads our bytes back into the same values
    assert d.tick == 987654 and d.foot_force == [10, 50, -3, 200] and d.bms_state.cell_vol == list(range(3000, 3015))
    assert d.motor_state[11].q == pytest.approx(1.1) and d.motor_state[11].temperature == 41
    assert d.imu_state.temperature == -5 and d.power_a == -2.25 and d.crc == st.crc()
    assert d.serialize() == payload
