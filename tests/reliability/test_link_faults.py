"""Fault and abuse matrix, part 3: the Go2 link. A late link and a second commander end in DAMP, with the default
``Go2Hal`` settings, through the real zenoh wire (``Go2Emulator`` in this process -> loopback -> ``Go2Hal`` ->
``ControlLoop`` at 50 Hz in real time), and no stiff LowCmd of ours follows the damping.

Rows (issue 12 "Why" bullet -> test):
* a steady 50 ms state delay collapsed the robot while we kept walking ->
  ``test_a_late_link_damps_within_half_a_second`` (in process, walking) and
  ``test_emulator_delay_fault_from_the_command_line_damps`` (the two CLIs, the issue's
  ``unilegs-emulate go2 --fault delay=50``); a delay inside the bound does not damp ->
  ``test_a_small_delay_does_not_damp``;
* another LowCmd publisher while walking had all its frames applied -> ``test_a_second_commander_while_walking_damps``;
  one started before us ->
  ``tests/hal/test_go2_end_to_end.py::test_another_lowcmd_publisher_is_refused_before_any_command``
  (the default config: our controller is a zenoh client, the robot side routes the intruder's samples to it);
* ``unilegs-run --hal go2`` warns on a link that is neither loopback nor mutual TLS -> ``test_link_warning``.

Wall-clock bounds here are the issue's own (0.5 s) and generous against this VM's 40-120 ms stalls; the
second-commander bound is counted in control ticks, as in ``tests/hal/test_go2_faults.py``.
"""

from __future__ import annotations

import json
import socket
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import zenoh
from mcap.reader import make_reader

from tests.runtime.helpers import StubPolicy
from unilegs.contract import initial_action
from unilegs.hal.go2.backend import Go2Hal
from unilegs.hal.go2.emulator import Go2Emulator
from unilegs.hal.go2.messages import LowCmd
from unilegs.hal.go2.transport import ZenohOptions, link_warning, open_session
from unilegs.runtime import cli
from unilegs.runtime.clock import RealClock
from unilegs.runtime.loop import ControlLoop, LoopConfig, Mode
from unilegs.runtime.operator import OperatorInput
from unilegs.runtime.safety import SafetyConfig

zenoh.init_log_from_env_or("error")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class WatchedHal(Go2Hal):
    """Go2Hal that logs what it publishes (time, largest kp) and when the first foreign LowCmd arrived."""

    def __init__(self, *a, **kw) -> None:
        super().__init__(*a, **kw)
        self.published: list[tuple[float, float]] = []
        self.first_foreign_t: float | None = None

    def _publish(self) -> None:
        super()._publish()
        if self._payload is not None:
            self.published.append((time.monotonic(), float(LowCmd.decode(self._payload).kp[:12].max())))

    def _on_lowcmd(self, sample) -> None:
        att = sample.attachment
        if self.first_foreign_t is None and (att is None or att.to_bytes() != self.session_id):
            self.first_foreign_t = time.monotonic()
        super()._on_lowcmd(sample)


class Probe:
    def __init__(self) -> None:
        self.ticks, self.counters = [], []

    def tick(self, t: float, record: dict) -> None:
        self.ticks.append((t, record["mode"]))

    def event(self, *a) -> None:
        pass

    def hal_counters(self, t: float, hal: str, counters: dict) -> None:
        self.counters.append(dict(counters))


class AfterWalkTicks:
    """Calls ``action()`` once, after ``n`` ticks in WALK; records when."""

    def __init__(self, n: int, action) -> None:
        self.n, self.action, self.loop, self.count, self.t = n, action, None, 0, None

    def poll(self, now: float) -> OperatorInput:
        if self.t is None and self.loop is not None and self.loop.mode is Mode.WALK:
            self.count += 1
            if self.count > self.n:
                self.t = time.monotonic()
                self.action()
        return OperatorInput()

    def close(self) -> None:
        pass


def walk_with(go2, action, duration_s: float = 4.0, port: int | None = None, emu: Go2Emulator | None = None):
    port = port or free_port()
    emu = emu or Go2Emulator(go2, options=ZenohOptions(port=port), cmd_timeout_s=1.0, damp_kd=go2.damp_kd)
    emu.start()
    # Go2Hal's own defaults (state age 40 ms, stale 100 ms): the issue asks for the default config
    hal = WatchedHal(list(go2.joint_names), ZenohOptions(port=port), damp_kd=go2.damp_kd, command_timeout_s=1.0)
    probe = Probe()
    trigger = AfterWalkTicks(25, lambda: action(emu, port))
    try:
        hal.open()
        policy = StubPolicy(go2, lambda obs, n: initial_action(go2))  # holds the default pose: a well-behaved WALK
        cfg = LoopConfig(
            rate_hz=50.0,
            duration_s=duration_s,
            passive_s=0.2,
            stand_s=0.6,
            walk_after_s=0.1,
            exit_after_damp_s=0.3,
            safety=SafetyConfig(stale_state_s=0.3, overrun_s=1.0),
        )
        loop = ControlLoop(hal, go2, policy, trigger, RealClock(), cfg, recorder=probe, log=lambda *_: None)
        trigger.loop = loop
        loop.run()
    finally:
        hal.close()
        time.sleep(0.05)
        emu.stop()
    return SimpleNamespace(loop=loop, hal=hal, emu=emu, probe=probe, trigger=trigger)


def assert_no_stiff_after_damp(r) -> None:
    # from our first damping frame after the fault on (a write() already under way may still finish before it)
    damp_t = next(t for t, kp in r.hal.published if t >= r.hal.last_fault_t and kp == 0.0)
    after = [kp for t, kp in r.hal.published if t > damp_t]
    assert after and all(kp == 0.0 for kp in after), "we published a stiff LowCmd after damping"


def test_a_late_link_damps_within_half_a_second(go2):
    r = walk_with(go2, lambda emu, port: setattr(emu.faults, "delay_s", 0.05))
    assert r.trigger.t is not None, "never walked"
    assert r.loop.fault is not None and r.loop.fault.kind == "hal_damped", r.loop.fault
    assert "LowState late" in r.loop.fault.detail, r.loop.fault
    st = r.emu.stats
    damped_at_robot = r.emu.t0 + st["first_damp_t"]
    assert 0.0 < damped_at_robot - r.trigger.t < 0.5, damped_at_robot - r.trigger.t
    assert st["lowcmd_kp_after_damp"] == 0, st
    assert_no_stiff_after_damp(r)
    assert r.probe.counters[-1]["late_frames"] > 0 and r.probe.counters[-1]["max_state_age_ms"] > 45


def test_a_small_delay_does_not_damp(go2):
    r = walk_with(go2, lambda emu, port: setattr(emu.faults, "delay_s", 0.01), duration_s=3.5)
    assert r.trigger.t is not None, "never walked"
    assert r.loop.fault is None and not r.hal.stats["faults"], (r.loop.fault, r.hal.stats["faults"])
    assert r.probe.ticks[-1][1] == "WALK"  # walked to the end of the run
    # 10 ms, less what the offset may creep meanwhile (1 ms/s, ~2 s): seen, and below the 40 ms bound
    assert 3.0 < r.probe.counters[-1]["state_age_ms"] < 40.0, r.probe.counters[-1]


def test_a_second_commander_while_walking_damps(go2):
    state = {}

    def intrude(emu, port):  # another controller connected to the robot side, publishing stiff targets at 100 Hz
        s = open_session(ZenohOptions(mode="peer", port=port))
        pub = s.declare_publisher("rt/lowcmd")
        frame = LowCmd.go2()
        frame.kp[:12] = 40.0
        stop = threading.Event()

        def run():
            while not stop.wait(0.01):
                pub.put(frame.encode())

        t = threading.Thread(target=run, daemon=True)
        t.start()
        state.update(session=s, stop=stop, thread=t)

    try:
        r = walk_with(go2, intrude)
    finally:
        if state:
            state["stop"].set()
            state["thread"].join()
            state["session"].close()
    assert r.trigger.t is not None and r.hal.first_foreign_t is not None, "the intruder was never seen"
    assert r.loop.fault is not None and "another process is publishing" in r.loop.fault.detail, r.loop.fault
    # DAMP within 2 control periods of the first foreign sample reaching us, counted in ticks
    ticks = r.probe.ticks
    first_after = next(i for i, (t, _) in enumerate(ticks) if t >= r.hal.first_foreign_t)
    damp = next(i for i, (_, mode) in enumerate(ticks) if mode == "DAMP")
    assert damp <= first_after + 2, (damp, first_after)
    assert_no_stiff_after_damp(r)
    assert len(r.emu.stats["lowcmd_sources"]) == 2  # the robot heard both: we cannot silence the other one


def test_emulator_delay_fault_from_the_command_line_damps(tmp_path, capsys):
    from tests.hal.test_go2_end_to_end import Emulator, faults_line, transitions

    port = free_port()
    # L2+A at 2.5 s: the runtime is up by then (a chord already held when it starts does not fire)
    emu = Emulator(port, "--remote", "2.5:L2+A,4:", "--fault", "delay=50@5")  # during the stand
    try:
        rc = cli.main(
            [
                "--hal",
                "go2",
                "--port",
                str(port),
                "--no-policy",
                "--duration",
                "7",
                "--stale-ms",
                "300",
                "--overrun-ms",
                "500",
                "--record",
                str(tmp_path / "go2.mcap"),
            ]
        )
    finally:
        emu.stop()
    out = capsys.readouterr().out
    assert rc == cli.EXIT_FAULT, out
    assert transitions(out) == [("PASSIVE", "STAND"), ("STAND", "DAMP")], out
    assert "LowState late" in faults_line(out), out
    assert "late_frames" in out  # the HAL's counters in the summary
    st = emu.reports[-1]["stats"]
    assert 5.0 < st["first_damp_t"] < 5.5, st  # damping reached the robot within 0.5 s of the delay starting
    assert st["lowcmd_kp_after_damp"] == 0, st
    with open(tmp_path / "go2.mcap", "rb") as f:
        hal = [json.loads(m.data) for _, _, m in make_reader(f).iter_messages(topics=["/unilegs/hal"])]
    assert hal and hal[-1]["counters"]["late_frames"] > 0 and "LowState late" in hal[-1]["last_fault"]
    for report in emu.reports:  # --report-every carries position, heading-frame velocity and yaw rate
        assert len(report["pos"]) == 3 and len(report["v_heading"]) == 2
        assert all(np.isfinite([*report["pos"], *report["v_heading"], report["yaw"], report["yaw_rate"]]))


def test_link_warning(capsys):
    assert link_warning(ZenohOptions()) is None  # loopback default
    assert link_warning(ZenohOptions(connect=("tcp/127.0.0.1:7447",))) is None
    assert "neither loopback nor mutual TLS" in link_warning(ZenohOptions(connect=("tcp/192.168.123.18:7447",)))
    args = cli.build_parser().parse_args(["--hal", "go2", "--connect", "tcp/192.168.123.18:7447"])
    args.rate_hz = 50.0
    from unilegs.robot import load_robot

    cli.make_hal(args, load_robot("go2"))  # constructs only; nothing connects
    err = capsys.readouterr().err
    assert "WARNING" in err and "192.168.123.18" in err and "mutual TLS" in err


def test_link_warning_accepts_mutual_tls(tmp_path):
    conf = tmp_path / "mtls.json5"
    conf.write_text(
        '{ transport: { link: { protocols: ["tls"], tls: { root_ca_certificate: "/x/ca.pem", '
        'connect_certificate: "/x/c.pem", connect_private_key: "/x/c.key", enable_mtls: true } } } }'
    )
    assert link_warning(ZenohOptions(connect=("tls/192.168.123.18:7447",), config_file=Path(conf))) is None
    server_only = tmp_path / "tls.json5"
    server_only.write_text('{ transport: { link: { protocols: ["tls"], tls: { root_ca_certificate: "/x/ca.pem" } } } }')
    assert link_warning(ZenohOptions(connect=("tls/192.168.123.18:7447",), config_file=Path(server_only)))


class _Sample:
    def __init__(self, payload: bytes) -> None:
        self.payload = SimpleNamespace(to_bytes=lambda: payload)
        self.attachment = None


def test_state_age_from_the_robot_tick_across_the_u32_wrap():
    """The age estimator alone, frames fed by hand: the tick's offset to our clock is learned, a tick wrapping
    past 2^32 is still fresh, a 60 ms late frame reads as 60 ms, a tick going backwards is rejected."""
    from unilegs.hal.go2.messages import GO2_MOTOR_NAMES, LowState

    hal = Go2Hal(GO2_MOTOR_NAMES)  # never opened: _on_state is fed by hand
    st = LowState.go2()
    t0, base = time.monotonic(), (1 << 32) - 40  # the robot's ms tick wraps 40 ms in

    def feed(late_ms: float = 0.0) -> None:
        st.tick = (base + int((time.monotonic() - t0) * 1e3 - late_ms)) % (1 << 32)
        hal._on_state(_Sample(st.encode()))

    for _ in range(50):
        feed()
        time.sleep(0.002)
    s = hal.stats
    assert s["frames"] >= 45 and s["old_tick"] == 0, s  # crossed the wrap without a rejection
    assert s["state_age_ms"] < 20.0, s  # loose: this VM can stall between the two clock reads
    time.sleep(0.002)
    feed(late_ms=60.0)  # the same wall time, sampled 60 ms earlier: older than the last frame -> rejected
    assert hal.stats["old_tick"] == 1
    time.sleep(0.07)
    feed(late_ms=60.0)  # a fresh tick that arrives 60 ms after it was sampled
    s = hal.stats
    assert 55.0 < s["state_age_ms"] < 100.0 and s["late_frames"] == 1, s


def test_two_controllers_started_together_both_refuse(go2):
    """Neither publishes before enable(), so the owner check alone would let both enable: the liveliness tokens
    every Go2Hal declares make each see the other and refuse; once one is gone the other enables."""
    port = free_port()
    emu = Go2Emulator(go2, options=ZenohOptions(port=port), cmd_timeout_s=1.0, damp_kd=go2.damp_kd)
    emu.start()
    a = Go2Hal(list(go2.joint_names), ZenohOptions(port=port), damp_kd=go2.damp_kd)
    b = Go2Hal(list(go2.joint_names), ZenohOptions(port=port), damp_kd=go2.damp_kd)
    try:
        a.open()
        b.open()
        for hal in (a, b):
            try:
                hal.enable()
                raise AssertionError("enabled next to another controller")
            except Exception as e:  # noqa: BLE001
                assert "another unilegs controller" in str(e), e
        b.close()
        deadline = time.monotonic() + 3.0
        while a.stats["other_controllers"] and time.monotonic() < deadline:
            time.sleep(0.05)
        a.enable()  # alone now
        assert a.lifecycle.value == "active"
    finally:
        a.close()
        b.close()
        emu.stop()
    assert set(emu.stats["lowcmd_sources"]) == {a.session_id.hex()[:8]}  # only a ever commanded
