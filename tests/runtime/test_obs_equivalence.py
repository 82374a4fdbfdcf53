"""The runtime assembles the same observation as the training env for the same MuJoCo state.

One contract, two producers: the training env reads the state from ``mujoco.batch`` arrays, the runtime from a HAL
``RobotState`` (IMU sensors, joints by name). For random states of every robot, both frames must agree to float
precision, and so must the H-frame history after a reset.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from unilegs.hal.sim import SimHal
from unilegs.robot import available_robots, load_robot
from unilegs.runtime.loop import ControlLoop
from unilegs.training.env import LocomotionEnv
from unilegs.training.evaluate import eval_config


def random_state(model, desc, rng):
    from unilegs.mjcf import home_qpos

    qpos = home_qpos(desc, model)
    qpos[:3] += rng.normal(0, 0.05, 3)
    quat = rng.normal(size=4) * np.array([1.0, 0.3, 0.3, 0.3]) + np.array([2.0, 0, 0, 0])
    qpos[3:7] = quat / np.linalg.norm(quat)
    qpos[7:] += rng.normal(0, 0.2, desc.num_joints)
    qvel = rng.normal(0, 1.0, model.nv)
    return qpos, qvel


@pytest.mark.parametrize("robot", available_robots())
def test_runtime_frame_equals_training_frame(robot):
    desc = load_robot(robot)
    env = LocomotionEnv(desc, eval_config("flat"), num_envs=1, seed=0)
    hal = SimHal(desc, realtime=False)
    hal.open()
    loop = ControlLoop(hal, desc, None, None, hal.clock, log=lambda *_: None)
    rng = np.random.default_rng(hash(robot) % 2**32)
    for _ in range(5):
        qpos, qvel = random_state(env.model, desc, rng)
        cmd = rng.uniform(-0.5, 0.5, 3)
        prev = rng.uniform(-1, 1, desc.num_joints)
        env.set_state(np.array([0]), qpos[None], qvel[None])
        env.set_commands(np.array([0]), cmd[None])
        env.set_prev_action(np.array([0]), prev[None])

        robot_sim = hal.robot
        robot_sim.data.qpos[:], robot_sim.data.qvel[:] = qpos, qvel
        mujoco.mj_forward(robot_sim.model, robot_sim.data)
        loop._prev_action = prev
        runtime = loop.observation_frame(robot_sim.state(), cmd)
        training = env.actor_frame()[0]
        np.testing.assert_allclose(runtime, training, rtol=0, atol=1e-9)

        # after a reset both histories hold H copies of that frame, oldest first
        loop.history.reset(runtime[None])
        np.testing.assert_allclose(loop.history.flat()[0], env.get_observations()["policy"][0].numpy(), atol=1e-6)
    hal.close()
