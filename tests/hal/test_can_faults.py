"""MIT-mode CAN faults: ``CanHal`` + ``ControlLoop`` (real time, 50 Hz) on a python-can virtual bus with 12 emulated
motors (one per Go2 joint) end in DAMP when a motor stops answering properly, and never send kp > 0 afterwards.

Lockstep is not available on a motor bus, so the loop runs in real time with generous limits (the test is about the
outcome, not this VM's scheduling). The fault goes on after the loop has been standing for a few ticks and hits one
motor (FL calf, id 6) unless said otherwise. Detection is checked in ticks as in ``test_go2_faults.py``: the DAMP tick
is at most 2 ticks after the HAL's own watchdog fired, and that watchdog fired within its reply timeout of the last
fresh sweep (``assert_hal_watchdog_then_loop``).
"""

from __future__ import annotations

import time
import uuid
from types import SimpleNamespace

import can
import numpy as np
import pytest

from unilegs.hal.base import Lifecycle
from unilegs.hal.can.backend import CanHal
from unilegs.hal.can.emulator import CanFaults, MitMotorEmulator
from unilegs.hal.can.mit import ENTER_MOTOR_MODE, MitRanges, pack_command, unpack_reply
from unilegs.runtime.clock import RealClock
from unilegs.runtime.loop import ControlLoop, LoopConfig, Mode
from unilegs.runtime.operator import OperatorInput
from unilegs.runtime.safety import SafetyConfig

STALE_S = 0.3
REPLY_TIMEOUT_S = 0.2  # the HAL's own per-motor watchdog, shorter than the loop's: it fires first
HAL_SCHED_SLACK_S = 0.05  # see assert_hal_watchdog_then_loop
FAULTY = 6  # FL_calf_joint (description joint 5)
FAULTY_JOINT = "FL_calf_joint"


def config(channel: str, joint_names, reply_timeout_s: float = REPLY_TIMEOUT_S) -> dict:
    return {
        "interface": "virtual", "channel": channel, "rate_hz": 100, "reply_timeout_s": reply_timeout_s, "damp_kd": 2.0,
        "defaults": {"v_min": -50, "v_max": 50, "t_min": -25, "t_max": 25},
        "motors": {name: {"id": i + 1} for i, name in enumerate(joint_names)},
    }  # fmt: skip


class Probe:
    def __init__(self, hal: CanHal) -> None:
        self.hal, self.ticks, self.events = hal, [], []

    def tick(self, t: float, record: dict) -> None:
        self.ticks.append((t, record["mode"], self.hal.last_seq))

    def event(self, t: float, kind: str, detail: str) -> None:
        self.events.append((t, kind, detail))


class RecordingCanHal(CanHal):
    last_seq = None

    def read(self):
        s = super().read()
        self.last_seq = None if s is None else s.seq
        return s


class Injector:
    """Switches the emulator's faults on after ``after`` ticks in STAND."""

    def __init__(self, emu: MitMotorEmulator, probe: Probe, faults: CanFaults, after: int = 10) -> None:
        self.emu, self.probe, self.faults, self.after = emu, probe, faults, after
        self.loop: ControlLoop | None = None
        self.in_mode, self.tick = 0, None

    def poll(self, now: float) -> OperatorInput:
        if self.tick is None and self.loop is not None and self.loop.mode is Mode.STAND:
            self.in_mode += 1
            if self.in_mode > self.after:
                self.hal_stats = self.probe.hal.stats
                self.emu.faults = self.faults
                self.tick = len(self.probe.ticks)
        return OperatorInput()

    def close(self) -> None:
        pass


def run_with_fault(
    go2, faults: CanFaults, duration_s: float = 4.0, stale_s: float = STALE_S, reply_timeout_s: float = REPLY_TIMEOUT_S
):
    channel = f"unilegs-faults-{uuid.uuid4().hex}"
    names = list(go2.joint_names)
    hal = RecordingCanHal(names, config(channel, names, reply_timeout_s))
    ranges = {mid: hal.ranges[i] for i, mid in enumerate(hal.ids)}
    # Motors start in the default pose (free rotors have no gravity: "standing" is holding it); a generous firmware
    # watchdog, as the HAL's 100 Hz sender can stall on this VM.
    start = {mid: float(go2.default_pose[i]) for i, mid in enumerate(hal.ids)}
    emu = MitMotorEmulator(channel, ranges, watchdog_s=0.5, initial_p=start, seed=1)
    try:
        hal.open()
        probe = Probe(hal)
        inj = Injector(emu, probe, faults)
        cfg = LoopConfig(
            rate_hz=50.0,
            duration_s=duration_s,
            auto=True,
            passive_s=0.2,
            stand_s=0.4,
            exit_after_damp_s=0.2,
            safety=SafetyConfig(stale_state_s=stale_s, overrun_s=1.0),
        )
        loop = ControlLoop(hal, go2, None, inj, RealClock(), cfg, recorder=probe, log=lambda *_: None)
        inj.loop = loop
        stats = loop.run()
        hal_stats = hal.stats
    finally:
        hal.close()
        time.sleep(0.05)
        emu.close()
    return SimpleNamespace(loop=loop, stats=stats, probe=probe, inj=inj, hal=hal, hal_stats=hal_stats, emu=emu)


def assert_safe_damp(r, kind: str) -> int:
    assert r.inj.tick is not None, "never stood"
    assert r.loop.mode is Mode.DAMP and r.loop.fault is not None, r.stats.summary()
    assert r.loop.fault.kind == kind, r.loop.fault
    assert not any(d.startswith("exception") for _, d in r.stats.faults), r.stats.faults
    k = next(i for i, tk in enumerate(r.probe.ticks) if tk[1] == "DAMP")
    assert k > r.inj.tick
    assert r.hal.lifecycle is Lifecycle.FINALIZED
    for mid, m in r.emu.motors.items():
        assert m.kp_frames > 0 and m.first_damp_t is not None, (mid, m)  # stiff while standing, then damping
        assert m.kp_after_damp == 0, (mid, m)  # no kp > 0 frame on the bus after damping began
        assert m.first_damp_t >= r.probe.ticks[r.inj.tick][0]  # the damping began after the fault went on
    return k


def assert_hal_watchdog_then_loop(r, k: int) -> None:
    """The HAL's watchdog fired within its reply timeout, and the loop was in DAMP within 2 ticks of it.

    Two bounds, because two threads act: the HAL's 100 Hz sender thread detects the silent motor (reply timeout + one
    send period to send the unanswered frame + one to check it, plus ``HAL_SCHED_SLACK_S`` for this VM, whose threads
    are measured to wake up to 42 ms late at p99; the bound stays below the loop's own 0.3 s stale limit, and the
    fault kind already proves the HAL fired first), then the loop's damping follows within 2 control periods (or in the
    tick that was under way when the HAL fired).
    """
    ticks = r.probe.ticks
    fresh = [i for i in range(1, k) if ticks[i][2] != ticks[i - 1][2]]
    assert fresh and ticks[fresh[-1]][0] > ticks[r.inj.tick][0] - 0.5 * STALE_S, "stale before the fault"
    t_fault = r.hal.last_fault_t
    assert t_fault is not None and t_fault > ticks[fresh[-1]][0], (t_fault, ticks[fresh[-1]][0])
    hal_period = 1.0 / 100
    assert t_fault - ticks[fresh[-1]][0] <= REPLY_TIMEOUT_S + 2 * hal_period + HAL_SCHED_SLACK_S
    # A tick's time is taken when it starts, and the HAL thread can fire while a tick is under way: that tick
    # (the last one to start before the fault) may already see the damping, one tick before the first to start after.
    k_first = next(i for i, tk in enumerate(ticks) if tk[0] > t_fault)
    assert -1 <= k - k_first <= 2, (k, k_first)


@pytest.mark.parametrize(
    "faults",
    [
        pytest.param(CanFaults(drop=1.0, motors=frozenset({FAULTY})), id="drop-all"),
        pytest.param(CanFaults(freeze=True, motors=frozenset({FAULTY})), id="freeze"),
        pytest.param(CanFaults(corrupt=1.0, motors=frozenset({FAULTY})), id="corrupt-all"),
        pytest.param(CanFaults(delay_s=3 * STALE_S, motors=frozenset({FAULTY})), id="delay"),
    ],
)
def test_a_motor_that_stops_answering_ends_in_damp(go2, faults):
    r = run_with_fault(go2, faults)
    # The HAL's own watchdog (reply timeout 0.2 s < the loop's 0.3 s) damps first; the loop follows it at once.
    k = assert_safe_damp(r, "hal_damped")
    assert_hal_watchdog_then_loop(r, k)
    # ... and it named the motor.
    assert FAULTY_JOINT in r.hal_stats["stale"] and any(FAULTY_JOINT in f for f in r.hal_stats["faults"])
    frozen = r.emu.motors[FAULTY]
    if faults.freeze:
        assert frozen.cmd.kp > 0  # the hung motor never processed the damping: why the others must damp at once
    else:
        assert frozen.cmd.kp == 0  # it still listens: damped like the rest
    for mid, m in r.emu.motors.items():
        if mid != FAULTY or not faults.freeze:
            assert m.cmd.kp == 0 and m.cmd.kd > 0


def test_the_full_scale_sentinel_is_caught_as_a_joint_velocity_fault(go2):
    r = run_with_fault(go2, CanFaults(nan=True, motors=frozenset({FAULTY})))
    assert_safe_damp(r, "joint_velocity")
    assert FAULTY_JOINT in str(r.loop.fault)


@pytest.mark.parametrize(
    "faults,replies_per_frame,min_fresh",
    [
        # Half the replies of every motor lost: a sweep (all 12 answered) completes every ~5 sends, ~20 Hz.
        pytest.param(CanFaults(drop=0.5), (0.3, 0.7), 0.2, id="drop-half"),
        pytest.param(CanFaults(duplicate=1.0), (1.6, 2.1), 0.5, id="duplicate"),
    ],
)
def test_lossy_and_duplicated_replies_do_not_damp(go2, faults, replies_per_frame, min_fresh):
    # Generous watchdogs: this is about lossy links not being faults, not about timing (a VM stall is not a loss).
    r = run_with_fault(go2, faults, duration_s=2.2, stale_s=1.0, reply_timeout_s=1.0)
    assert r.inj.tick is not None and r.loop.fault is None, r.stats.summary()
    after = r.probe.ticks[r.inj.tick :]
    assert len(after) >= 40 and all(m == "STAND" for _, m, _ in after)
    fresh = sum(after[i][2] != after[i - 1][2] for i in range(1, len(after)))
    assert fresh >= min_fresh * (len(after) - 1)  # the state kept arriving
    assert r.hal_stats["faults"] == [] and r.hal_stats["stale"] == []
    before = r.inj.hal_stats  # the fault was really on: replies per frame sent, after vs at the injection
    ratio = (r.hal_stats["replies"] - before["replies"]) / (r.hal_stats["sent"] - before["sent"])
    lo, hi = replies_per_frame
    assert lo < ratio < hi, ratio


def test_emulator_fault_frames():
    """Each CAN fault, frame by frame, against one emulated motor."""
    r = MitRanges(v_min=-50, v_max=50)
    channel = f"unilegs-faults-{uuid.uuid4().hex}"
    with MitMotorEmulator(channel, {5: r, 6: r}, watchdog_s=1.0) as emu:
        bus = can.Bus(channel=channel, interface="virtual")
        try:

            def exchange(data: bytes, motor: int = 5, expect: int = 1) -> list[bytes]:
                """Send one frame; collect replies until ``expect`` came (or 2 s), then 30 ms more for extras."""
                bus.send(can.Message(arbitration_id=motor, data=data, is_extended_id=False))
                out, end = [], time.monotonic() + (2.0 if expect else 0.1)
                while len(out) < expect and (m := bus.recv(timeout=max(0.0, end - time.monotonic()))) is not None:
                    out.append(bytes(m.data))
                while (m := bus.recv(timeout=0.03 if expect else max(0.0, end - time.monotonic()))) is not None:
                    out.append(bytes(m.data))
                return out

            stiff = pack_command(0.0, 0.0, 40.0, 1.0, 0.0, r)
            assert len(exchange(ENTER_MOTOR_MODE)) == 1
            emu.faults = CanFaults(duplicate=1.0)
            assert len(exchange(stiff, expect=2)) == 2
            emu.faults = CanFaults(drop=1.0)
            assert exchange(stiff, expect=0) == []
            emu.faults = CanFaults(corrupt=1.0)
            bad = [exchange(stiff)[0] for _ in range(8)]
            assert all(len(b) == 5 or b[0] not in (5, 6) for b in bad) and {len(b) for b in bad} == {5, 8}
            emu.faults = CanFaults(nan=True)
            rep = unpack_reply(exchange(stiff)[0], r)
            assert rep.motor_id == 5 and rep.p == r.p_max and rep.v == r.v_max
            emu.faults = CanFaults(delay_s=0.15)
            t0 = time.monotonic()
            got = exchange(stiff)
            assert len(got) == 1 and time.monotonic() - t0 >= 0.15
            emu.faults = CanFaults(freeze=True, motors=frozenset({5}))
            assert exchange(pack_command(0.0, 0.0, 0.0, 1.0, 0.0, r), expect=0) == []  # hung: no reply ...
            assert emu.snapshot(5).cmd.kp == pytest.approx(40.0, abs=0.2)  # ... and the damping was not applied
            assert len(exchange(ENTER_MOTOR_MODE, motor=6)) == 1  # the other motor is unaffected
            emu.faults = CanFaults()
            assert len(exchange(stiff)) == 1
            m5 = emu.snapshot(5)
            # counted at the bus: a damping frame (the frozen one), then a stiff one after it
            assert m5.first_damp_t is not None and m5.kp_after_damp == 1 and m5.damp_frames == 1
            assert np.isfinite(emu.stats["first_damp_t"])
        finally:
            bus.shutdown()
