"""One target limiter: the training env and the runtime's safety filter clamp joint targets identically.

The observation-equivalence idea applied to actions: for the same targets, previous targets and joint state, the
limits the env applies at every policy step (``LocomotionEnv.limits``) and the ones the runtime applies at every tick
(``SafetyFilter.limit_targets``) give the same numbers, for every robot, and a policy's whole action range is
reachable (never clamped by the joint margin)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from unilegs.contract import ActionMapping, TargetLimits
from unilegs.robot import available_robots, load_robot
from unilegs.runtime.safety import SafetyFilter
from unilegs.training.env import LocomotionEnv
from unilegs.training.evaluate import eval_config


@pytest.mark.parametrize("robot", available_robots())
def test_env_and_safety_filter_clamp_alike(robot):
    desc = load_robot(robot)
    env = LocomotionEnv(desc, eval_config("flat"), num_envs=1, seed=0)
    safety = SafetyFilter(desc)
    rng = np.random.default_rng(7)
    lo, hi = desc.joint_lower - 0.5, desc.joint_upper + 0.5
    acted: set[str] = set()
    for _ in range(200):
        target, prev, q = (rng.uniform(lo, hi) for _ in range(3))
        ours = env.limits.apply(target[None], prev[None], q[None], env.kp)[0]
        theirs, counts = safety.limit_targets(target, prev, q, np.full(desc.num_joints, desc.kp))
        np.testing.assert_array_equal(ours, theirs)
        acted |= set(counts)
    assert acted == set(TargetLimits.NAMES)  # every limit was exercised


@pytest.mark.parametrize("robot", available_robots())
def test_every_action_is_reachable_inside_the_margin(robot):
    desc = load_robot(robot)
    limits = TargetLimits.from_robot(desc)
    ends = ActionMapping.from_robot(desc).to_targets(np.array([[-1.0] * desc.num_joints, [1.0] * desc.num_joints]))
    assert np.all(ends >= limits.lower - 1e-12) and np.all(ends <= limits.upper + 1e-12)


def test_the_env_step_applies_the_filter_to_the_measured_state():
    """Through a real step: the env's applied targets equal the runtime's clamp of the same (action, previous, q)."""
    desc = load_robot("a1")
    env = LocomotionEnv(desc, eval_config("flat"), num_envs=3, seed=0)
    safety = SafetyFilter(desc)
    rng = np.random.default_rng(0)
    for _ in range(5):
        a = rng.uniform(-1.5, 1.5, (3, desc.num_joints)).astype(np.float32)  # what a policy hands the env
        prev, q = env.prev_targets.copy(), env.qpos[:, env._qidx].copy()
        env.step(torch.from_numpy(a))
        kp = np.full(desc.num_joints, desc.kp)
        want = [
            safety.limit_targets(env.mapping.to_targets(a[i].astype(np.float64)), prev[i], q[i], kp)[0]
            for i in range(3)
        ]
        np.testing.assert_allclose(env.prev_targets, np.array(want), rtol=0, atol=1e-12)
