"""MIT-mode CAN: frame packing worked by hand, reply decoding, and CanHal against the virtual-bus motor emulator."""

from __future__ import annotations

import time
import uuid

import can
import numpy as np
import pytest
from waiting import wait_until  # noqa: I001  (tests/hal/waiting.py)

from unilegs.hal.base import HalError, HalStateError, JointCommand, Lifecycle
from unilegs.hal.can.backend import CanHal
from unilegs.hal.can.emulator import MitMotorEmulator
from unilegs.hal.can.mit import (
    ENTER_MOTOR_MODE,
    EXIT_MOTOR_MODE,
    ZERO_POSITION,
    MitRanges,
    float_to_uint,
    pack_command,
    pack_reply,
    uint_to_float,
    unpack_command,
    unpack_reply,
)

KATZ = MitRanges()  # P ±12.5, V ±65, KP 0..500, KD 0..5, T ±18
AK80_9 = MitRanges(v_min=-50, v_max=50, t_min=-18, t_max=18)


# ---- frames worked by hand -------------------------------------------------------------------------------------------


def test_special_frames():
    assert ENTER_MOTOR_MODE.hex() == "fffffffffffffffc"
    assert EXIT_MOTOR_MODE.hex() == "fffffffffffffffd"
    assert ZERO_POSITION.hex() == "fffffffffffffffe"


def test_pack_zero_command_by_hand():
    # p: (0 + 12.5) * 65535 / 25 = 32767.5 -> 32767 = 0x7FFF      v: (0 + 65) * 4095 / 130 = 2047.5 -> 0x7FF
    # kp = kd = 0 -> 0x000                                            t: (0 + 18) * 4095 / 36 = 2047.5 -> 0x7FF
    # d0 d1 = 7F FF; d2 = v >> 4 = 7F; d3 = (v & F) << 4 | kp >> 8 = F0; d4 = kp & FF = 00
    # d5 = kd >> 4 = 00; d6 = (kd & F) << 4 | t >> 8 = 07; d7 = t & FF = FF
    assert pack_command(0, 0, 0, 0, 0, KATZ).hex(" ") == "7f ff 7f f0 00 00 07 ff"


def test_pack_command_by_hand():
    # p 1.0:  13.5 * 65535 / 25 = 35388.9 -> 35388 = 0x8A3C
    # v -2.0: 63 * 4095 / 130 = 1984.5 -> 1984 = 0x7C0
    # kp 50:  50 * 4095 / 500 = 409.5 -> 409 = 0x199
    # kd 1.5: 1.5 * 4095 / 5 = 1228.5 -> 1228 = 0x4CC
    # t 3.0:  21 * 4095 / 36 = 2388.75 -> 2388 = 0x954
    # d0 d1 = 8A 3C; d2 = 0x7C0 >> 4 = 7C; d3 = 0 << 4 | 0x199 >> 8 = 01; d4 = 99
    # d5 = 0x4CC >> 4 = 4C; d6 = 0xC << 4 | 0x954 >> 8 = C9; d7 = 54
    assert pack_command(1.0, -2.0, 50.0, 1.5, 3.0, KATZ).hex(" ") == "8a 3c 7c 01 99 4c c9 54"
    # The same command with AK80-9 ranges (V ±50): v = 48 * 4095 / 100 = 1965.6 -> 1965 = 0x7AD -> d2 7A, d3 D1
    assert pack_command(1.0, -2.0, 50.0, 1.5, 3.0, AK80_9).hex(" ") == "8a 3c 7a d1 99 4c c9 54"


def test_pack_clamps_out_of_range_values():
    # p 100 -> P_MAX -> 0xFFFF; v -999 -> 0x000; kp 1e4 -> 0xFFF; kd -1 -> 0x000; t 99 -> 0xFFF
    assert pack_command(100, -999, 1e4, -1, 99, KATZ).hex(" ") == "ff ff 00 0f ff 00 0f ff"


def test_scaling_helpers():
    assert float_to_uint(0.0, -12.5, 12.5, 16) == 0x7FFF
    assert float_to_uint(12.5, -12.5, 12.5, 16) == 0xFFFF
    assert uint_to_float(0xFFF, 0, 500, 12) == 500.0
    assert uint_to_float(0x7FF, -65, 65, 12) == pytest.approx(-0.015873, abs=1e-6)  # 0 is not exactly representable


def test_unpack_command_inverts_pack_within_one_lsb():
    rng = np.random.default_rng(0)
    for _ in range(50):
        p, v, t = rng.uniform(-12, 12), rng.uniform(-60, 60), rng.uniform(-17, 17)
        kp, kd = rng.uniform(0, 500), rng.uniform(0, 5)
        c = unpack_command(pack_command(p, v, kp, kd, t, KATZ), KATZ)
        assert abs(c.p - p) <= 25 / 65535 and abs(c.v - v) <= 130 / 4095 and abs(c.t_ff - t) <= 36 / 4095
        assert abs(c.kp - kp) <= 500 / 4095 and abs(c.kd - kd) <= 5 / 4095


def test_unpack_reply_by_hand():
    # id 1 | p 0x8A3C | v 0x7C0 | tau 0x954 | temperature 30 | error 0
    # d3 = 0x7C0 >> 4 = 7C; d4 = (0x7C0 & F) << 4 | 0x954 >> 8 = 09; d5 = 54
    data = bytes.fromhex("018a3c7c09541e00")
    r = unpack_reply(data, KATZ)
    assert r.motor_id == 1 and r.temperature == 30 and r.error == 0 and r.vbus is None
    assert r.p == pytest.approx(35388 * 25 / 65535 - 12.5)  # 0.99969
    assert r.v == pytest.approx(1984 * 130 / 4095 - 65)  # -2.01587
    assert r.tau == pytest.approx(2388 * 36 / 4095 - 18)  # 2.99341
    assert pack_reply(1, r.p, r.v, r.tau, KATZ, temperature=30) == data
    katz7 = unpack_reply(data[:6] + b"\xff", KATZ)  # Katz: 7th byte = bus voltage over 0..40 V
    assert katz7.vbus == pytest.approx(40.0) and katz7.temperature is None
    assert unpack_reply(data[:6], KATZ).error is None  # old 6-byte firmware
    hot = unpack_reply(data[:7] + b"\x01", KATZ)
    assert hot.error == 1
    with pytest.raises(ValueError):
        unpack_reply(data[:5], KATZ)


def test_ranges_are_validated():
    with pytest.raises(ValueError, match="unknown MIT range keys"):
        MitRanges.from_dict({"p_min": -1, "pmax": 1})
    with pytest.raises(ValueError, match="min 5 must be below max -5"):
        MitRanges(t_min=5, t_max=-5)
    assert MitRanges.from_dict({"v_min": -50, "v_max": 50}).v_max == 50


# ---- CanHal on a virtual bus -----------------------------------------------------------------------------------------

NAMES = ["FL_hip_joint", "FL_thigh_joint", "FL_calf_joint", "FR_hip_joint"]


def config(channel: str, **kw) -> dict:
    return {
        "interface": "virtual",
        "channel": channel,
        "rate_hz": 200,
        "reply_timeout_s": 0.3,  # generous: the test machine is shared
        "damp_kd": 2.0,
        "defaults": {"v_min": -50, "v_max": 50},
        # ids deliberately not in description order, one motor mounted reversed with an offset
        "motors": {
            "FR_hip_joint": {"id": 1},
            "FL_hip_joint": {"id": 3, "direction": -1, "offset": 0.5},
            "FL_thigh_joint": {"id": 2, "t_min": -25, "t_max": 25},
            "FL_calf_joint": {"id": 4},
        },
        **kw,
    }


@pytest.fixture
def rig():
    channel = f"unilegs-test-{uuid.uuid4().hex}"
    hal = CanHal(NAMES, config(channel))
    ranges = {mid: hal.ranges[i] for i, mid in enumerate(hal.ids)}
    emu = MitMotorEmulator(channel, ranges, watchdog_s=0.5, initial_p={3: 0.3, 2: -0.4})
    yield hal, emu
    hal.close()
    emu.close()


def pd(q, kp=30.0, kd=1.0) -> JointCommand:
    n = len(q)
    z = np.zeros(n)
    return JointCommand(q=np.asarray(q, float), dq=z, kp=np.full(n, kp), kd=np.full(n, kd), tau_ff=z.copy())


def test_config_is_mapped_by_name_or_refused():
    good = config("x")
    with pytest.raises(HalError, match="no motor for \\['FR_hip_joint'\\]"):
        CanHal(NAMES, {**good, "motors": {k: v for k, v in good["motors"].items() if k != "FR_hip_joint"}})
    with pytest.raises(HalError, match="no joint for \\['RR_hip_joint'\\]"):
        CanHal(NAMES, {**good, "motors": {**good["motors"], "RR_hip_joint": {"id": 9}}})
    with pytest.raises(HalError, match="unique"):
        CanHal(NAMES, {**good, "motors": {**good["motors"], "FL_calf_joint": {"id": 1}}})
    with pytest.raises(HalError, match="FL_calf_joint.*unknown MIT range keys"):
        CanHal(NAMES, {**good, "motors": {**good["motors"], "FL_calf_joint": {"id": 4, "tmax": 3}}})
    hal = CanHal(NAMES, good)
    assert hal.ids == [3, 2, 4, 1] and hal.ranges[1].t_max == 25 and hal.ranges[0].v_max == 50


def test_read_enable_track_damp_close(rig):
    hal, emu = rig
    hal.open()
    assert hal.lifecycle is Lifecycle.INACTIVE
    s = hal.read()
    # FL_hip: motor 3 at p = 0.3, direction -1, offset 0.5 -> q = 0.2; FL_thigh: motor 2 at -0.4.
    assert s.q[0] == pytest.approx(0.2, abs=1e-3) and s.q[1] == pytest.approx(-0.4, abs=1e-3)
    assert s.foot_contact is None and list(s.quat) == [1, 0, 0, 0]
    assert not any(emu.snapshot(m).motor_mode for m in (1, 2, 3, 4))  # INACTIVE commands nothing
    with pytest.raises(HalStateError):
        hal.write(pd(np.zeros(4)))

    hal.enable()
    assert wait_until(lambda: all(emu.snapshot(m).motor_mode for m in (1, 2, 3, 4)), 1.0)
    target = np.array([0.6, 0.8, -1.0, 0.1])
    t_end = time.monotonic() + 0.8
    while time.monotonic() < t_end:
        hal.write(pd(target))
        time.sleep(0.02)  # a 50 Hz policy; the HAL thread keeps 200 Hz
    s2 = hal.read()
    np.testing.assert_allclose(s2.q, target, atol=0.02)
    assert s2.seq > s.seq and s2.timestamp > s.timestamp
    # The emulated shafts sit where the mapping says: motor = direction * (q - offset).
    assert emu.snapshot(3).p == pytest.approx(-(0.6 - 0.5), abs=0.02)
    assert emu.snapshot(1).p == pytest.approx(0.1, abs=0.02)

    hal.damp()
    assert hal.lifecycle is Lifecycle.DAMPING
    hal.write(pd(target, kp=100.0))  # ignored
    before = emu.snapshot(1).frames
    time.sleep(0.2)
    for m in (1, 2, 3, 4):
        c = emu.snapshot(m).cmd
        assert c.kp == 0.0 and c.kd == pytest.approx(2.0, abs=5 / 4095)
    assert emu.snapshot(1).frames - before >= 10  # damping keeps being sent (40 frames at the nominal 200 Hz)
    hal.close()
    assert hal.lifecycle is Lifecycle.FINALIZED
    assert wait_until(lambda: not any(emu.snapshot(m).motor_mode for m in (1, 2, 3, 4)), 1.0)  # exited on close
    hal.close()  # idempotent
    assert hal.stats["faults"] == []


def test_a_silent_motor_is_a_fault(rig):
    hal, emu = rig
    hal.open()
    hal.enable()
    hal.write(pd(np.zeros(4)))
    seq = hal.read().seq
    emu.silence(4)  # FL_calf_joint
    assert wait_until(lambda: hal.lifecycle is Lifecycle.DAMPING, 2.0)
    st = hal.stats
    assert st["stale"] == ["FL_calf_joint"] and "FL_calf_joint" in st["faults"][-1]
    frozen = hal.read().seq
    assert frozen >= seq
    time.sleep(0.1)
    assert hal.read().seq == frozen  # no complete sweep without motor 4: read() shows the state is not fresh
    assert emu.snapshot(1).cmd.kp == 0.0  # the others are damped


def test_open_names_the_motor_that_does_not_answer():
    channel = f"unilegs-test-{uuid.uuid4().hex}"
    hal = CanHal(NAMES, config(channel, connect_timeout_s=0.3))
    with MitMotorEmulator(channel, {1: AK80_9, 2: AK80_9, 3: AK80_9}):  # no motor 4
        with pytest.raises(HalError, match=r"FL_calf_joint \(id 4\)"):
            hal.open()
    assert hal.lifecycle is Lifecycle.UNCONFIGURED


def test_emulator_answers_every_frame_and_has_a_watchdog():
    channel = f"unilegs-test-{uuid.uuid4().hex}"
    with MitMotorEmulator(channel, {7: KATZ}, watchdog_s=0.05) as emu:
        bus = can.Bus(channel=channel, interface="virtual")
        try:
            for data in (ENTER_MOTOR_MODE, pack_command(0.0, 0.0, 40.0, 1.0, 0.0, KATZ)):
                bus.send(can.Message(arbitration_id=7, data=data, is_extended_id=False))
                reply = bus.recv(timeout=1.0)
                assert reply is not None and reply.arbitration_id == 0 and reply.data[0] == 7 and len(reply.data) == 8
            assert emu.snapshot(7).cmd.kp == pytest.approx(40.0, abs=0.2)
            time.sleep(0.1)  # no command for longer than the watchdog: gains are zeroed (free spin)
            assert emu.snapshot(7).cmd.kp == 0.0 and emu.snapshot(7).cmd.kd == 0.0
        finally:
            bus.shutdown()
