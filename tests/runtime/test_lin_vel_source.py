"""A configured base-linear-velocity source lifts the refusal on a robot backend, and is never trusted stale.

The sim HAL stands in for a robot here by dropping its own ``base_lin_vel``, so the policy can only read the source.
"""

from __future__ import annotations

import json
import socket
import sys
import time
from pathlib import Path

import numpy as np

from unilegs.hal.base import HalError
from unilegs.runtime import cli as run_cli
from unilegs.runtime.estimate import StreamedVector, ZenohLinVel
from unilegs.runtime.policy import OnnxPolicy

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))


def test_streamed_vector_parses_expires_and_counts_garbage():
    t = [0.0]
    v = StreamedVector(lambda: t[0], timeout_s=0.1)
    assert v.latest(0.0) is None
    v.offer(b"[0.4, -0.1, 0.02]")
    np.testing.assert_array_equal(v.latest(0.05), [0.4, -0.1, 0.02])
    assert v.latest(0.11) is None  # older than the timeout: no value, not the old one
    for bad in (b"[1, 2]", b"[1, 2, NaN]", b"nope", b'{"vx": 1}'):
        v.offer(bad)
    assert v.rejected == 4


def _walk(policy, go2, source, seconds=13.5):
    from runtime_rollout import VelocityProbe

    from unilegs.hal.sim import SimHal
    from unilegs.runtime.loop import ControlLoop, LoopConfig
    from unilegs.runtime.operator import FixedCommand

    hal = SimHal(go2, realtime=False)
    state_of = hal.robot.state

    def like_a_robot(*args, **kwargs):  # a real robot's state: no base_lin_vel
        state = state_of(*args, **kwargs)
        state.base_lin_vel = None
        return state

    hal.robot.state = like_a_robot
    hal.open()
    probe = VelocityProbe(hal)
    loop = ControlLoop(
        hal,
        go2,
        policy,
        FixedCommand((0.5, 0.0, 0.0)),
        hal.clock,
        LoopConfig(duration_s=seconds),
        recorder=probe,
        log=lambda *_: None,
        lin_vel_source=source(hal),
    )
    loop.run()
    hal.close()
    return loop, probe


def test_the_policy_walks_on_the_source_alone(wrapped, go2):
    class Estimator:  # a perfect estimator: the simulator's truth, delivered through the source interface
        def __init__(self, hal):
            self.hal = hal

        def latest(self, now):
            return self.hal.robot.base_lin_vel()

    loop, probe = _walk(OnnxPolicy.load(wrapped, go2), go2, Estimator)
    assert loop.fault is None, loop.fault
    assert probe.walk_means()[0] >= 0.35


def test_a_source_that_goes_silent_damps_the_robot(wrapped, go2):
    class Dies:  # fresh until 6 s, then nothing (latest() is None once older than its timeout)
        def __init__(self, hal):
            self.hal = hal

        def latest(self, now):
            return self.hal.robot.base_lin_vel() if now < 6.0 else None

    loop, probe = _walk(OnnxPolicy.load(wrapped, go2), go2, Dies, seconds=8.0)
    assert loop.fault is not None and "base_lin_vel" in str(loop.fault)
    damp = [t for t, a, b in loop.stats.transitions if b == "DAMP"]
    assert damp and 6.0 <= damp[0] <= 6.0 + 0.05  # at the first tick without a fresh value


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_zenoh_source_receives_the_estimators_samples():
    from unilegs.hal.go2.transport import ZenohOptions, open_session

    port = free_port()
    robot_side = open_session(ZenohOptions(serve=True, port=port, prefix="go2"))
    source = ZenohLinVel(time.monotonic, ZenohOptions(port=port, prefix="go2"), timeout_s=0.5)
    try:
        assert source.key == "go2/unilegs/base_lin_vel"
        pub = robot_side.declare_publisher(source.key)
        deadline = time.monotonic() + 5.0
        while source.latest(time.monotonic()) is None and time.monotonic() < deadline:
            pub.put(json.dumps([0.42, 0.0, -0.01]))
            time.sleep(0.05)
        np.testing.assert_allclose(source.latest(time.monotonic()), [0.42, 0.0, -0.01])
        pub.put(b"garbage")
        time.sleep(0.2)
        assert source.rejected >= 1
    finally:
        source.close()
        robot_side.close()


def test_cli_accepts_base_lin_vel_on_go2_with_a_source_and_refuses_without(wrapped, monkeypatch, capsys):
    made = []

    def fake_hal(*args):
        made.append(True)
        raise HalError("stop here: the refusal was passed")

    monkeypatch.setattr(run_cli, "make_hal", fake_hal)
    rc = run_cli.main(["--hal", "go2", "--robot", "go2", "--policy", str(wrapped), "--lin-vel-source", "zenoh"])
    assert made and rc == run_cli.EXIT_USAGE and "the refusal was passed" in capsys.readouterr().err
    made.clear()
    rc = run_cli.main(["--hal", "go2", "--robot", "go2", "--policy", str(wrapped)])
    err = capsys.readouterr().err
    assert not made and rc == run_cli.EXIT_REFUSED and "--lin-vel-source zenoh" in err
    rc = run_cli.main(
        [
            "--hal",
            "go2",
            "--robot",
            "go2",
            "--policy",
            str(wrapped),
            "--lin-vel-source",
            "zenoh",
            "--lin-vel-timeout-ms",
            "nan",
        ]
    )
    assert not made and rc == run_cli.EXIT_USAGE and "--lin-vel-timeout-ms" in capsys.readouterr().err
