"""The loop's rehearsal before each deadline (``LoopConfig.warm_s``) warms the caches and changes nothing else."""

from __future__ import annotations

import numpy as np
import pytest

from tests.runtime.helpers import StubPolicy, lockstep_loop
from unilegs.runtime import cli
from unilegs.runtime.operator import FixedCommand
from unilegs.runtime.policy import OnnxPolicy


class CommandProbe:
    """Records what every tick sent and what the simulated robot did."""

    def __init__(self, hal) -> None:
        self.hal, self.ticks, self.events = hal, [], []

    def tick(self, t: float, record: dict) -> None:
        self.ticks.append(
            (t, record["mode"], record.get("q_target"), record.get("action"), self.hal.robot.data.qpos.copy())
        )

    def event(self, t: float, kind: str, detail: str) -> None:
        self.events.append((t, kind, detail))


def walk_ticks_of(probe: CommandProbe) -> int:
    """Ticks that ran the policy."""
    return sum(m == "WALK" and a is not None for _, m, _, a, _ in probe.ticks)


def walk(desc, policy, warm_s: float, rate_hz: float = 50.0, duration: float = 3.0):
    hal, loop, _ = lockstep_loop(
        desc,
        policy,
        duration=duration,
        operator=FixedCommand((0.5, 0.0, 0.0)),
        passive_s=0.2,
        stand_s=0.5,
        walk_after_s=0.1,
        warm_s=warm_s,
        rate_hz=rate_hz,
    )
    probe = CommandProbe(hal)
    loop.recorder = probe
    try:
        loop.run()
    finally:
        hal.close()
    return loop, probe


def test_rehearsal_runs_once_per_walk_tick_and_changes_no_command(go2):
    """The shipped student walks 3 s in lockstep with and without the rehearsal: every command, action, simulated
    state and safety count is bit-identical, and the rehearsal ran the policy once after every WALK tick."""
    runs = {}
    for warm_s in (0.0, 1e-3):
        policy, warmed = counting_shipped_policy(go2)
        loop, probe = walk(go2, policy, warm_s)
        runs[warm_s] = (loop, probe, warmed)
    (cold, cold_probe, cold_warmed), (warm, warm_probe, warm_warmed) = runs[0.0], runs[1e-3]
    walk_ticks = walk_ticks_of(warm_probe)
    assert walk_ticks > 100 and not cold_warmed
    assert len(warm_warmed) == walk_ticks  # before every deadline that follows a WALK tick (the last: the stop)
    assert cold.fault is None and warm.fault is None
    assert len(cold_probe.ticks) == len(warm_probe.ticks)
    for a, b in zip(cold_probe.ticks, warm_probe.ticks, strict=True):
        assert a[0] == b[0] and a[1] == b[1]
        for x, y in zip(a[2:], b[2:], strict=True):
            assert (x is None and y is None) or np.array_equal(x, y)
    assert cold.safety.counts == warm.safety.counts and sum(warm.safety.counts.values()) > 0
    assert cold.stats.transitions == warm.stats.transitions


def counting_shipped_policy(go2):
    policy = OnnxPolicy.load(cli.shipped_policy("go2"), go2)
    warmed, inner = [], policy.warm
    policy.warm = lambda obs: (warmed.append(obs.copy()), inner(obs))[1]
    return policy, warmed


def test_a_rehearsal_that_cannot_end_warm_s_before_the_deadline_is_skipped(go2):
    """warm_s beyond half the control period (11 ms of 20 ms) leaves no room: the loop never rehearses (and still runs
    the policy). At the policy's own 50 Hz: at 200 Hz a 50 Hz student may trip a safety limit, which is not this
    test's subject."""
    policy, warmed = counting_shipped_policy(go2)
    loop, probe = walk(go2, policy, warm_s=11e-3, duration=2.0)
    assert walk_ticks_of(probe) > 50 and not warmed and loop.fault is None


def test_a_policy_without_warm_is_never_run_twice(go2):
    """A plain callable may hold state (a recurrent policy, a test's counter): it runs exactly once per WALK tick."""
    from unilegs.contract import initial_action

    a0 = initial_action(go2)
    policy = StubPolicy(go2, lambda obs, k: a0)
    loop, probe = walk(go2, policy, warm_s=1e-3)
    assert loop.fault is None
    assert policy.calls == walk_ticks_of(probe) > 100


@pytest.mark.parametrize("field", ["q", "dq", "quat", "gyro"])
def test_check_state_names_the_non_finite_field_and_ignores_overflowing_sums(go2, field):
    from unilegs.hal.base import RobotState
    from unilegs.runtime.safety import SafetyFilter

    f = SafetyFilter(go2)
    big = RobotState(
        0.0, np.full(12, 1e308), np.zeros(12), np.zeros(12), np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(3)
    )
    with pytest.warns(RuntimeWarning, match="overflow"):  # numpy says so; the state is finite, no fault
        assert f.check_state(big, check_tilt=True) is None
    s = RobotState(
        0.0, go2.default_pose.copy(), np.zeros(12), np.zeros(12), np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(3)
    )
    getattr(s, field)[1] = np.inf
    fault = f.check_state(s, check_tilt=True)
    assert fault is not None and fault.kind == "nan_state" and f"non-finite {field}" in fault.detail
