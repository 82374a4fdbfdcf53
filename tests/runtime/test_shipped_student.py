"""The quick start's default policy: the shipped Go2 student (never trained on Go2) walks through the whole runtime."""

from __future__ import annotations

import numpy as np
import pytest

from unilegs.hal.sim import SimHal
from unilegs.robot import load_robot
from unilegs.runtime import cli
from unilegs.runtime.loop import ControlLoop, LoopConfig
from unilegs.runtime.operator import FixedCommand
from unilegs.runtime.policy import OnnxPolicy

WALK_S = 8.0


@pytest.fixture(scope="module")
def go2_policy():
    desc = load_robot("go2")
    path = cli.shipped_policy("go2")
    assert path is not None, "unilegs/configs/policies/student_go2.onnx must ship (unilegs-run's default policy)"
    policy = OnnxPolicy.load(path, desc)
    prov = policy.meta["provenance"]
    assert policy.meta["robot"] == "go2" and prov["zero_shot"] is True  # Go2 never entered distillation
    assert "go2" not in prov["train_robots"] and prov["student"] in ("mlp", "transformer")
    return desc, policy


@pytest.mark.parametrize("cmd", [(0.5, 0.0, 0.0), (0.0, 0.0, 0.0)], ids=["forward", "stand"])
def test_shipped_student_walks_go2_zero_shot(go2_policy, cmd):
    desc, policy = go2_policy
    hal = SimHal(desc, realtime=False)
    hal.open()
    try:
        cfg = LoopConfig(duration_s=3.0 + WALK_S, passive_s=0.5, stand_s=2.0, walk_after_s=0.5)
        loop = ControlLoop(hal, desc, policy, FixedCommand(cmd), hal.clock, cfg, log=lambda *_: None)
        x0 = hal.robot.data.qpos[:2].copy()
        loop.run()
        moved = hal.robot.data.qpos[:2] - x0
        height = float(hal.robot.data.qpos[2])
    finally:
        hal.close()
    assert loop.fault is None, loop.fault  # no tilt, limit or NaN fault: it stayed up all along
    assert height > 0.6 * desc.base_height
    dist = float(np.linalg.norm(moved))
    if cmd[0] > 0:
        assert dist > 0.5 * cmd[0] * WALK_S, moved  # at least half the commanded distance
    else:
        # a zero command does not walk off; zero-shot, the shipped Transformer-DAgger student still drifts a little
        # (measured 0.23 m in 8 s, where the 0.5 m/s command walks 5.38 m; the session-7 student drifted 0.58 m, the
        # MLP-DAgger shipped before it 1.28 m)
        assert dist < 1.0, moved
