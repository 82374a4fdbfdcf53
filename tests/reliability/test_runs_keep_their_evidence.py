"""Fault and abuse matrix, part 2: nothing is lost from a run, and the evidence is visible.

Rows (issue 12 "Why" bullet -> test):
* ``kill -9`` after 5 s left a 0-byte MCAP -> ``test_kill_9_loses_at_most_the_last_second_of_the_recording``;
* SIGTERM did not damp, printed no summary, left 0 bytes ->
  ``test_sigterm_damps_prints_the_summary_and_closes_the_file``;
* RSS grew from per-tick lists -> ``test_run_statistics_stay_bounded`` (the 30-minute figure is
  ``benchmarks/bench_rss.py``, a benchmark, not a test);
* the HAL's counters reached neither the summary nor the recording -> ``test_hal_counters_reach_summary_and_recording``
  (the Go2 counters: ``test_link_faults.py``);
* a remote button already held at start fired at once -> ``test_a_button_held_at_start_does_not_fire``;
* after an overrun, 17 catch-up ticks fired within 1 ms -> ``test_no_catch_up_burst_after_a_stall``; the wait is
  bounded by the stop time -> ``test_the_last_wait_ends_at_the_stop_time``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

from unilegs.hal.go2.messages import Remote
from unilegs.hal.sim import SimHal
from unilegs.runtime.clock import RealClock
from unilegs.runtime.loop import ControlLoop, LoopConfig
from unilegs.runtime.operator import DAMP, Go2RemoteInput, OperatorInput
from unilegs.runtime.safety import SafetyConfig
from unilegs.runtime.telemetry import BOUNDED_EVENTS, RunStats, Samples

RUN = [sys.executable, "-m", "unilegs.runtime.cli", "--hal", "sim", "--cmd", "0.5,0,0"]


def start_run(tmp_path: Path, *flags: str) -> tuple[subprocess.Popen, Path]:
    mcap = tmp_path / "run.mcap"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [*RUN, "--record", str(mcap), *flags], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )
    return proc, mcap


def wait_for_line(proc: subprocess.Popen, needle: str, timeout: float = 90.0) -> list[str]:
    """Read stdout until a line contains ``needle``; returns the lines read."""
    lines, end = [], time.monotonic() + timeout
    while time.monotonic() < end:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        if needle in line:
            return lines
    proc.kill()
    raise AssertionError(f"never printed {needle!r}: {lines} {proc.stderr.read()}")


def read_partial(path: Path) -> list[tuple[str, dict]]:
    """Every message up to where the file ends (a killed writer leaves no footer)."""
    out, channels = [], {}
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f).records:
                kind = type(rec).__name__
                if kind == "Channel":
                    channels[rec.id] = rec.topic
                elif kind == "Message":
                    out.append((channels[rec.channel_id], json.loads(rec.data)))
        except Exception:  # noqa: BLE001  the truncated tail: everything before it was read
            pass
    return out


def test_kill_9_loses_at_most_the_last_second_of_the_recording(tmp_path):
    proc, mcap = start_run(tmp_path, "--duration", "60")
    try:
        wait_for_line(proc, "PASSIVE -> STAND")  # the loop is running: 1 s of PASSIVE is behind it
        time.sleep(4.0)
        t_kill = time.monotonic()  # the runtime's clock is CLOCK_MONOTONIC too, shared by every process
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        proc.kill()
    assert mcap.stat().st_size > 0
    msgs = read_partial(mcap)
    ticks = [m["t"] for topic, m in msgs if topic == "/unilegs/tick"]
    assert len(ticks) > 200, len(ticks)  # ~5 s at 50 Hz, less what the kill took with it
    assert t_kill - ticks[-1] < 1.0, f"lost {t_kill - ticks[-1]:.2f} s"
    assert any(topic == "/unilegs/event" and m["detail"] == "PASSIVE->STAND" for topic, m in msgs)


def test_sigterm_damps_prints_the_summary_and_closes_the_file(tmp_path):
    proc, mcap = start_run(tmp_path, "--duration", "60")
    try:
        wait_for_line(proc, "STAND -> WALK")
        time.sleep(1.0)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert "Traceback" not in err
    assert "WALK -> DAMP" in out and "unilegs-run summary" in out and "stopped by SIGTERM" in out, out
    with open(mcap, "rb") as f:  # closed properly: the summary section is there, the seeking reader reads it
        reader = make_reader(f)
        assert reader.get_summary() is not None
        msgs = [(ch.topic, json.loads(m.data)) for _, ch, m in reader.iter_messages()]
    damp_t = next(m["t"] for topic, m in msgs if topic == "/unilegs/event" and m["detail"] == "WALK->DAMP")
    after = [m for topic, m in msgs if topic == "/unilegs/tick" and m["t"] >= damp_t]
    assert all(m["mode"] == "DAMP" and max(m.get("kp", [0.0])) == 0.0 for m in after)  # 0 stiff commands after
    assert any(topic == "/unilegs/hal" for topic, _ in msgs)


def test_run_statistics_stay_bounded():
    s = Samples(capacity=100)
    for i in range(1000):
        s.append(float(i))
    assert len(s) == 1000 and s.retained == 100 and s.max == 999.0
    assert list(s.values()) == [float(i) for i in range(900, 1000)]  # the newest, oldest first
    stats = RunStats(period=0.02)
    for i in range(3 * BOUNDED_EVENTS):
        stats.faults.append((i * 0.02, "exception: the same error every tick"))
    assert len(stats.faults) == BOUNDED_EVENTS and stats.faults.dropped == 2 * BOUNDED_EVENTS
    assert f"(+{2 * BOUNDED_EVENTS} more)" in stats.summary()
    # memory: the ring is allocated (and touched) up front; appending a day of ticks allocates nothing
    big = Samples()
    before = big._buf.nbytes
    for _ in range(200_000):
        big.append(1e-3)
    assert big._buf.nbytes == before and len(big) == 200_000


def test_hal_counters_reach_summary_and_recording(go2, tmp_path):
    from unilegs.runtime.telemetry import McapRecorder

    hal = SimHal(go2, realtime=False)
    hal.open()
    rec = McapRecorder(tmp_path / "r.mcap")
    loop = ControlLoop(hal, go2, None, None, hal.clock, LoopConfig(duration_s=3.0), rec, log=lambda *_: None)
    stats = loop.run()
    hal.close()
    rec.close()
    assert "hal counters    states" in stats.summary()
    with open(tmp_path / "r.mcap", "rb") as f:
        hal_msgs = [json.loads(m.data) for _, ch, m in make_reader(f).iter_messages(topics=["/unilegs/hal"])]
    assert 3 <= len(hal_msgs) <= 5  # 1 Hz over 3 s, plus the final one
    assert hal_msgs[-1]["counters"]["states"] > hal_msgs[0]["counters"]["states"] > 0


class _FakeRemoteHal:
    remote = Remote.pressing("L2", "B")


def test_a_button_held_at_start_does_not_fire(go2):
    hal = _FakeRemoteHal()
    src = Go2RemoteInput(hal, go2.command_ranges)
    assert src.poll(0.0).events == [] and src.poll(0.02).events == []  # held since before we started: ignored
    hal.remote = Remote()
    assert src.poll(0.04).events == []
    hal.remote = Remote.pressing("L2", "B")
    assert src.poll(0.06).events == [DAMP]  # a real press fires
    assert src.poll(0.08).events == []  # once


class _StallOnce:
    """Operator input whose poll stalls the loop once for ``stall_s`` (a hung terminal, a VM stall)."""

    def __init__(self, at_tick: int, stall_s: float) -> None:
        self.n, self.at, self.stall_s = 0, at_tick, stall_s

    def poll(self, now: float) -> OperatorInput:
        self.n += 1
        if self.n == self.at:
            time.sleep(self.stall_s)
        return OperatorInput()

    def close(self) -> None:
        pass


class _Ticks:
    def __init__(self) -> None:
        self.t = []

    def tick(self, t: float, record: dict) -> None:
        self.t.append(t)

    def event(self, *a) -> None:
        pass

    def hal_counters(self, *a) -> None:
        pass


def test_no_catch_up_burst_after_a_stall(go2):
    hal = SimHal(go2, realtime=True)
    hal.open()
    ticks = _Ticks()
    cfg = LoopConfig(rate_hz=50.0, duration_s=2.0, safety=SafetyConfig(overrun_s=2.0, stale_state_s=2.0))
    loop = ControlLoop(
        hal, go2, None, _StallOnce(at_tick=20, stall_s=0.35), RealClock(), cfg, ticks, log=lambda *_: None
    )
    stats = loop.run()
    hal.close()
    gaps = np.diff(ticks.t)
    assert gaps.max() > 0.3  # the stall happened
    # before: ~17 ticks fired back to back to catch up; now the next tick is the next grid point still ahead
    assert (gaps < 0.5 * loop.period).sum() <= 1, np.round(gaps[gaps < 0.5 * loop.period], 4)
    assert stats.missed >= 1 and stats.skipped >= 15
    assert abs(len(stats.compute) + stats.skipped - 100) <= 2  # the grid itself did not drift


def test_the_last_wait_ends_at_the_stop_time(go2):
    hal = SimHal(go2, realtime=True)
    hal.open()
    cfg = LoopConfig(rate_hz=1.0, duration_s=1.5)  # deadlines at 0, 1, 2 s: the stop at 1.5 s must not wait to 2
    loop = ControlLoop(hal, go2, None, None, RealClock(), cfg, log=lambda *_: None)
    t0 = time.monotonic()
    loop.run()
    hal.close()
    assert time.monotonic() - t0 < 1.9


def test_the_recorder_keeps_no_per_chunk_state(tmp_path):
    """The MCAP writer's per-chunk index list is emptied at every flush (it grew RSS by ~1.5 MB/hour)."""
    from unilegs.runtime.telemetry import McapRecorder

    rec = McapRecorder(tmp_path / "r.mcap", flush_s=0.01)
    assert rec._writer._Writer__chunk_indices == []  # the attribute exists in the pinned mcap version
    for i in range(50):
        rec.tick(i * 0.02, {"t": i * 0.02, "mode": "PASSIVE"})
        time.sleep(0.005)
    time.sleep(0.05)
    assert len(rec._writer._Writer__chunk_indices) <= 1
    rec.close()
    with open(tmp_path / "r.mcap", "rb") as f:
        assert len(list(make_reader(f).iter_messages())) == 50
