"""Every fault the Go2 emulator injects ends in DAMP within 2 control periods of becoming detectable, through the real
zenoh wire: ``Go2Emulator`` (in this process, its own thread and zenoh session) -> loopback -> ``Go2Hal`` ->
``ControlLoop`` (real time, 50 Hz). Benign link faults (half the frames lost, every frame duplicated) must not damp.

How "within 2 control periods" is measured, in ticks rather than wall-clock bounds (this VM stalls 40-120 ms at p99):

* a probe records, for every tick, the tick time, the mode after the tick and the ``seq`` of the state the tick read;
* stale-type faults (drop all, delay, corrupt all, freeze, silence) become detectable ``stale_state_s`` after the last
  tick that saw a fresh ``seq``; the DAMP tick must be at most 2 ticks after the first tick past that moment;
* NaN becomes detectable when the first NaN frame reaches the HAL (its ``_on_state``); the DAMP tick must be at most 2
  ticks after the first tick that started after that arrival.

The emulator counts every stiff (kp > 0) LowCmd it receives after the first damping frame: it must stay 0.
"""

from __future__ import annotations

import socket
import time
from types import SimpleNamespace

import numpy as np
import pytest
import zenoh

from tests.runtime.helpers import StubPolicy
from unilegs.contract import initial_action
from unilegs.hal.base import Lifecycle
from unilegs.hal.go2.backend import Go2Hal
from unilegs.hal.go2.emulator import EmulatorFaults, Go2Emulator
from unilegs.hal.go2.messages import GO2_MOTOR_NAMES, FrameCrcError, LowCmd, LowState
from unilegs.hal.go2.transport import ZenohOptions
from unilegs.runtime.clock import RealClock
from unilegs.runtime.loop import ControlLoop, LoopConfig, Mode
from unilegs.runtime.operator import OperatorInput
from unilegs.runtime.safety import SafetyConfig

zenoh.init_log_from_env_or("error")

RATE_HZ = 50.0
STALE_S = 0.3  # the loop's stale-state limit in these tests (15 ticks)
BENIGN_STALE_S = 0.5  # generous: a lossy link that still delivers must not trip it on a noisy VM
INJECT_AFTER_TICKS = 10  # ticks in the target mode before the fault is switched on


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class RecordingHal(Go2Hal):
    """Go2Hal that remembers the state each read() returned and when the first NaN frame arrived."""

    last_read = None
    first_nan_t: float | None = None

    def read(self):
        s = super().read()
        self.last_read = s
        return s

    def _on_state(self, sample) -> None:
        super()._on_state(sample)
        if self.first_nan_t is None:
            with self._state_lock:
                st, t = self._state, self._state_t
            if st is not None and np.isnan(st.q[:12]).any():
                self.first_nan_t = t


class Probe:
    """Recorder stand-in: (tick time, mode after the tick, seq read, state had NaN) per tick, and the events."""

    def __init__(self, hal: RecordingHal) -> None:
        self.hal, self.ticks, self.events = hal, [], []

    def tick(self, t: float, record: dict) -> None:
        s = self.hal.last_read
        nan = s is not None and not np.all(np.isfinite(s.q))
        self.ticks.append((t, record["mode"], None if s is None else s.seq, nan))

    def event(self, t: float, kind: str, detail: str) -> None:
        self.events.append((t, kind, detail))


class Injector:
    """Operator input that switches emulator faults on after ``after`` ticks in ``mode``; no operator events."""

    def __init__(self, emu: Go2Emulator, probe: Probe, mode: Mode, faults: dict, after: int = INJECT_AFTER_TICKS):
        self.emu, self.probe, self.mode, self.faults, self.after = emu, probe, mode, faults, after
        self.loop: ControlLoop | None = None
        self.in_mode = 0
        self.tick: int | None = None  # index (in probe.ticks) of the tick that injected
        self.hal_stats: dict = {}

    def poll(self, now: float) -> OperatorInput:
        if self.tick is None and self.loop is not None and self.loop.mode is self.mode:
            self.in_mode += 1
            if self.in_mode > self.after:
                self.hal_stats = self.probe.hal.stats
                for name, value in self.faults.items():
                    setattr(self.emu.faults, name, value)
                self.tick = len(self.probe.ticks)  # this tick is recorded next
        return OperatorInput()

    def close(self) -> None:
        pass


def run_with_fault(go2, faults: dict, mode: Mode, stale_s: float, duration_s: float):
    port = free_port()
    emu = Go2Emulator(go2, options=ZenohOptions(port=port), cmd_timeout_s=1.0, damp_kd=go2.damp_kd)
    emu.start()
    # The HAL's own stale watchdog is set wider than the loop's, so the loop's reaction is what gets measured (the
    # HAL's is covered in test_go2_zenoh.py); its command watchdog is generous (the test is not about GIL stalls).
    hal = RecordingHal(
        list(go2.joint_names),
        ZenohOptions(port=port),
        state_timeout_s=2 * stale_s,
        command_timeout_s=1.0,
        damp_kd=go2.damp_kd,
    )
    try:
        hal.open()
        probe = Probe(hal)
        inj = Injector(emu, probe, mode, faults)
        policy = StubPolicy(go2, lambda obs, n: initial_action(go2))  # holds the default pose: a well-behaved WALK
        cfg = LoopConfig(
            rate_hz=RATE_HZ,
            duration_s=duration_s,
            auto=True,
            passive_s=0.2,
            stand_s=0.6,
            walk_after_s=0.1,
            exit_after_damp_s=0.2,
            safety=SafetyConfig(stale_state_s=stale_s, overrun_s=1.0),
        )
        loop = ControlLoop(hal, go2, policy, inj, RealClock(), cfg, recorder=probe, log=lambda *_: None)
        inj.loop = loop
        stats = loop.run()  # must return: every fault is handled inside the loop
    finally:
        hal.close()
        time.sleep(0.05)  # the last damping frames in flight
        emu.stop()
    return SimpleNamespace(loop=loop, stats=stats, probe=probe, inj=inj, hal=hal, emu=emu)


def damp_tick(r) -> int:
    return next(i for i, (_, mode, _, _) in enumerate(r.probe.ticks) if mode == "DAMP")


def assert_safe_damp(r, kind: str) -> int:
    """Ended in DAMP for ``kind``, after the injection, no exception, nothing stiff reached the robot afterwards."""
    assert r.inj.tick is not None, "the loop never reached the mode the fault was to be injected in"
    assert r.loop.mode is Mode.DAMP and r.loop.fault is not None, r.stats.summary()
    assert r.loop.fault.kind == kind, r.loop.fault
    assert not any(d.startswith("exception") for _, d in r.stats.faults), r.stats.faults
    k = damp_tick(r)
    assert k > r.inj.tick, "damped before the fault was injected"
    assert all(m == "DAMP" for _, m, _, _ in r.probe.ticks[k:])  # latched
    assert r.hal.lifecycle is Lifecycle.FINALIZED
    st = r.emu.stats
    assert st["lowcmd_kp"] > 0 and st["first_damp_t"] is not None  # stiff before, then damping reached the robot
    assert r.emu.t0 + st["first_damp_t"] >= r.probe.ticks[r.inj.tick][0]  # ... after the fault went on
    assert st["lowcmd_kp_after_damp"] == 0, st
    assert st["lowcmd_rejected"] == 0 and st["lowcmd_bad_level"] == 0
    cmd, timed_out = r.emu.current_command()
    assert not timed_out and np.all(cmd.kp == 0) and np.all(cmd.kd > 0)  # the robot holds our damping command
    return k


STALE_FAULTS = [
    pytest.param({"drop": 1.0}, Mode.STAND, id="drop-all"),
    pytest.param({"delay_s": 4 * STALE_S}, Mode.WALK, id="delay"),
    pytest.param({"corrupt": 1.0}, Mode.STAND, id="corrupt-all"),
    pytest.param({"freeze": True}, Mode.WALK, id="freeze"),
    pytest.param({"silence": True}, Mode.STAND, id="silence"),
]


@pytest.mark.parametrize("faults,mode", STALE_FAULTS)
def test_stale_type_fault_damps_within_two_ticks_of_the_stale_limit(go2, faults, mode):
    r = run_with_fault(go2, faults, mode, STALE_S, duration_s=5.0)
    k = assert_safe_damp(r, "stale_state")
    ticks = r.probe.ticks
    # The last tick that saw a fresh seq (the loop's own notion of "fresh", recomputed from what read() returned).
    fresh = [i for i in range(1, k) if ticks[i][2] != ticks[i - 1][2]]
    k_fresh = fresh[-1]
    # fresh up to (about) the injection: catch-up ticks after a stall of this VM may see no new frame
    assert ticks[k_fresh][0] > ticks[r.inj.tick][0] - 0.5 * STALE_S, "the state went stale before the fault"
    t_detectable = ticks[k_fresh][0] + STALE_S
    k_first = next(i for i, tk in enumerate(ticks) if tk[0] > t_detectable)
    assert 0 <= k - k_first <= 2, (k, k_first, ticks[k_fresh : k + 1])
    hs = r.hal.stats
    if "corrupt" in faults:
        assert hs["bad_crc"] > r.inj.hal_stats["bad_crc"] + 20  # frames kept coming; each failed the CRC, counted
    if "freeze" in faults:
        assert hs["repeated_tick"] > r.inj.hal_stats["repeated_tick"] + 20  # frames kept coming, all the same tick


def test_nan_state_damps_within_two_ticks_of_the_first_nan_frame(go2):
    r = run_with_fault(go2, {"nan": True}, Mode.WALK, STALE_S, duration_s=5.0)
    k = assert_safe_damp(r, "nan_state")
    assert r.hal.first_nan_t is not None
    ticks = r.probe.ticks
    k_first = next(i for i, tk in enumerate(ticks) if tk[0] > r.hal.first_nan_t)
    assert k - k_first <= 2, (k, k_first)
    assert ticks[k][3] and not any(tk[3] for tk in ticks[:k])  # damped on the first tick that read a NaN state


@pytest.mark.parametrize(
    "faults,mode",
    [pytest.param({"drop": 0.5}, Mode.WALK, id="drop-half"), pytest.param({"duplicate": 1.0}, Mode.STAND, id="dup")],
)
def test_benign_link_faults_do_not_damp(go2, faults, mode):
    r = run_with_fault(go2, faults, mode, BENIGN_STALE_S, duration_s=2.8)
    assert r.inj.tick is not None, "the loop never reached the mode the fault was to be injected in"
    assert r.loop.fault is None, r.stats.summary()
    after = r.probe.ticks[r.inj.tick :]
    assert len(after) >= 40 and all(m in ("STAND", "WALK") for _, m, _, _ in after)  # never damped
    fresh = sum(after[i][2] != after[i - 1][2] for i in range(1, len(after)))
    assert fresh >= 0.5 * (len(after) - 1)  # the state kept arriving (catch-up ticks after a VM stall see none)
    if "drop" in faults:  # the fault was really on: fresh frames per tick halved (500 Hz state, 50 Hz loop)
        before = r.probe.ticks[r.inj.tick - 25 : r.inj.tick + 1]  # half a second: the emulator's rate is noisy
        rate_before = (before[-1][2] - before[0][2]) / (len(before) - 1)
        rate_after = (after[-1][2] - after[0][2]) / (len(after) - 1)
        assert 0.25 < rate_after / rate_before < 0.75, (rate_before, rate_after)
    if "duplicate" in faults:
        assert r.hal.stats["repeated_tick"] > r.inj.hal_stats["repeated_tick"] + 50  # duplicates arrived, not fresh
    assert r.emu.stats["lowcmd_rejected"] == 0


class _Sample:
    def __init__(self, payload: bytes) -> None:
        self.payload = SimpleNamespace(to_bytes=lambda: payload)


def test_a_frame_whose_tick_did_not_advance_is_not_fresh():
    hal = Go2Hal(GO2_MOTOR_NAMES)  # never opened: _on_state is fed by hand
    st = LowState.go2()
    st.tick = 1000
    st.q[:12] = 0.1
    frame = st.encode()
    hal._on_state(_Sample(frame))
    s1 = hal.read()
    hal._on_state(_Sample(frame))  # frozen sender / duplicate: same tick
    s2 = hal.read()
    assert s2.seq == s1.seq and s2.timestamp == s1.timestamp and hal.stats["repeated_tick"] == 1
    st.tick = 1002
    hal._on_state(_Sample(st.encode()))
    s3 = hal.read()
    assert s3.seq == s1.seq + 1 and s3.timestamp > s1.timestamp and hal.stats["frames"] == 2


def test_emulator_counts_stiff_commands_after_damping(go2):
    emu = Go2Emulator(go2)  # not started: frames are fed to its LowCmd callback by hand

    def feed(kp: float) -> None:
        c = LowCmd.go2()
        c.kp[:12], c.kd[:12] = kp, 3.0
        emu._on_lowcmd(_Sample(c.encode()))

    for kp in (0.0, 0.0, 60.0, 60.0):  # enable (damping), then stand: no damp yet
        feed(kp)
    assert emu.stats["first_damp_t"] is None and emu.stats["lowcmd_kp"] == 2
    feed(0.0)  # the controller damps
    assert emu.stats["first_damp_t"] is not None and emu.stats["lowcmd_kp_after_damp"] == 0
    feed(20.0)  # a stiff command after damping: what every fault test checks never happens
    feed(0.0)
    assert emu.stats["lowcmd_kp_after_damp"] == 1 and emu.stats["lowcmd_damping"] == 4


def test_emulator_corruption_always_fails_the_crc(go2):
    emu = Go2Emulator(go2, faults=EmulatorFaults(corrupt=1.0), seed=3)
    sent: list[bytes] = []
    emu._pub = SimpleNamespace(put=sent.append)
    msg = LowState.go2()
    for _ in range(3000):  # a flipped byte lands anywhere the CRC covers, never in the 2 CDR-only padding bytes
        emu._publish_state(msg, 0.0)
    assert len(sent) == 3000
    for payload in sent:
        with pytest.raises(FrameCrcError):
            LowState.decode(payload)
