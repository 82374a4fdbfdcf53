"""The loop keeps absolute deadlines in real time: no drift, the right number of ticks."""

from __future__ import annotations

import time

from unilegs.hal.sim import SimHal
from unilegs.runtime.clock import RealClock
from unilegs.runtime.loop import ControlLoop, LoopConfig
from unilegs.runtime.safety import SafetyConfig


def test_real_time_loop_holds_its_rate(go2):
    hal = SimHal(go2, realtime=True)
    hal.open()
    # Generous watchdogs: this checks the rate, not the machine's scheduling noise (the benchmark measures jitter).
    cfg = LoopConfig(duration_s=3.0, rate_hz=50.0, safety=SafetyConfig(overrun_s=1.0, stale_state_s=1.0))
    loop = ControlLoop(hal, go2, None, None, RealClock(), cfg, log=lambda *_: None)
    t0 = time.monotonic()
    stats = loop.run()
    wall = time.monotonic() - t0
    hal.close()
    assert loop.fault is None, loop.fault
    # absolute deadlines: no drift; a tick given up after a missed deadline (resynchronisation) is counted as skipped
    assert abs(len(stats.compute) + stats.skipped - 150) <= 1
    assert 2.95 < wall < 3.5
    assert abs((stats.end - stats.start) - 3.0) < 0.05
    # simulated time followed wall time (the physics thread runs in real time)
    assert abs(hal.robot.time - wall) < 0.3


def test_real_clock_sleeps_until_the_deadline():
    clock = RealClock()
    t = clock.now() + 0.05
    clock.sleep_until(t)
    assert clock.now() >= t
