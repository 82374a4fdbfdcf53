"""Every robot description stands up and holds the stand through the runtime loop in lockstep sim."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import menagerie_available
from tests.runtime.helpers import lockstep_loop
from unilegs.robot import available_robots, load_robot

CASES = [(name, "builtin") for name in available_robots()] + [("go2", "menagerie")]


@pytest.mark.parametrize(("robot", "model"), CASES)
def test_stand_up_and_hold_for_5_s(robot, model):
    if model == "menagerie" and not menagerie_available():
        pytest.skip("MENAGERIE_ROOT not set")
    desc = load_robot(robot)
    passive, ramp, hold = 0.5, 2.0, 5.0
    hal, loop, probe = lockstep_loop(desc, duration=passive + ramp + hold, model=model, passive_s=passive, stand_s=ramp)
    try:
        loop.run()
    finally:
        hal.close()
    assert loop.fault is None, loop.fault
    assert [b for _, _, b in loop.stats.transitions[:1]] == ["STAND"]
    held = np.array([h for t, mode, h in probe.samples if mode == "STAND" and t >= passive + ramp])
    assert len(held) >= 5.0 * 50 - 2
    nominal = desc.base_height
    assert np.all(np.abs(held - nominal) <= 0.15 * nominal), (held.min(), held.max(), nominal)
    state = hal.read()
    assert np.all(np.isfinite(state.q))
    # Upright: gravity in the body frame points down.
    from unilegs.contract import projected_gravity

    assert projected_gravity(state.quat)[2] < -0.95
