"""The env's PD law in MuJoCo's actuators (``[env] pd = mujoco``) and in Python (``pd = python``) simulate the same."""

import mujoco
import numpy as np
import pytest
import torch

from unilegs.mjcf import build_model
from unilegs.robot import load_robot
from unilegs.training.env import LocomotionEnv
from unilegs.training.presets import load_config
from unilegs.training.sim import EngineError, pd_mode, pd_servo_model

N = 6


def cfg_with(pd: str, robot_family: bool = False) -> dict:
    """The cpu preset on flat ground, every randomisation item on (latencies, kp / kd scales, strength, offsets)."""
    over = {"env": {"num_envs": N, "nthread": 1, "pd": pd}, "terrain": {"kind": "flat"}}
    cfg = load_config("cpu", over)
    if robot_family:
        cfg["family"].update(enabled=True, count=4, held_out_count=2)
    return cfg


def run(robot: str, pd: str, steps: int, family: bool = False) -> list[dict]:
    env = LocomotionEnv(load_robot(robot), cfg_with(pd, family), seed=4)
    r = env.randomizer
    # every env gets a latency: 0 .. 4 physics steps of action latency, 0 .. 2 of observation latency
    r.action_latency[:] = np.arange(N) % 5
    r.obs_latency[:] = np.arange(N) % 3
    env.torque_limit = env.torque_limit * 0.3  # the PD's cap, lowered so that random actions saturate it
    rng = np.random.default_rng(1)
    out = []

    def motor_limit() -> np.ndarray:  # each env's motor torque limit (a family varies it per variant)
        per_env = env.batch.expanded("actuator_ctrlrange")
        return (env.model.actuator_ctrlrange if per_env is None else per_env)[..., env._aidx, 1]

    for _ in range(steps):
        a = torch.from_numpy(rng.normal(0.0, 1.0, (N, env.num_actions)).astype(np.float32))
        cap = np.minimum(r.strength * env.torque_limit, motor_limit())  # each env's saturation torque, this step
        obs, rew, done, _ = env.step(a)
        out.append(
            {
                "qpos": env.qpos.copy(),
                "tau": env.tau.copy(),
                "cap": cap,
                "policy": obs["policy"].numpy().copy(),
                "reward": rew.numpy().copy(),
                "done": done.numpy().copy(),
            }
        )
    return out


@pytest.mark.parametrize("robot,family", [("go2", False), ("a1", True)])
def test_pd_in_mujoco_simulates_what_the_python_pd_does(robot, family):
    py, mj = run(robot, "python", 30, family), run(robot, "mujoco", 30, family)
    saturated = 0
    for t, (a, b) in enumerate(zip(py, mj, strict=True)):
        for k in ("qpos", "policy", "done", "cap"):
            np.testing.assert_allclose(b[k], a[k], rtol=0, atol=1e-6, err_msg=f"{k} after policy step {t}")
        # the Python path records the torque it commands, which the motors' control range clamps (a strength > 1
        # can ask for more than the limit); the servos report what they apply
        np.testing.assert_allclose(b["tau"], np.clip(a["tau"], -a["cap"], a["cap"]), rtol=0, atol=1e-6)
        np.testing.assert_allclose(b["reward"], a["reward"], rtol=0, atol=1e-3)
        saturated += int(np.sum(np.isclose(np.abs(b["tau"]), a["cap"])))
    assert saturated > 0  # some motors saturated, so the comparison checked the caps too


def test_pd_mode_choices_and_bad_values():
    m = build_model(load_robot("go2"))
    acts = np.arange(m.nu)
    assert pd_mode({}, m, acts) == "mujoco"  # a config written before the key: the batch engine's default
    assert pd_mode({"engine": "warp"}, m, acts) == "python"
    assert pd_mode({"pd": "python"}, m, acts) == "python"
    with pytest.raises(EngineError, match="pd must be one of"):
        pd_mode({"pd": "c++"}, m, acts)
    with pytest.raises(EngineError, match="warp engine has no rollout"):
        pd_mode({"pd": "mujoco", "engine": "warp"}, m, acts)
    rk4 = build_model(load_robot("go2"))
    rk4.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4  # the servos' PD would be evaluated at RK4's inner stages
    assert pd_mode({}, rk4, acts) == "python"
    with pytest.raises(EngineError, match="integrator mjINT_RK4"):
        pd_mode({"pd": "mujoco"}, rk4, acts)
    with pytest.raises(EngineError, match="pd must be one of"):
        LocomotionEnv(load_robot("go2"), cfg_with("fast"), seed=0)


def test_servo_model_converts_torque_motors_only_and_leaves_the_original():
    desc = load_robot("go2")
    m = build_model(desc)
    servo = pd_servo_model(m, np.arange(m.nu))
    assert np.all(servo.actuator_biastype == mujoco.mjtBias.mjBIAS_AFFINE)
    assert np.all(servo.actuator_ctrllimited == 0) and np.all(servo.actuator_forcelimited == 1)
    np.testing.assert_array_equal(servo.actuator_forcerange, m.actuator_ctrlrange)  # the motor's torque limit
    assert np.all(m.actuator_biastype == mujoco.mjtBias.mjBIAS_NONE)  # a copy: the env's model keeps its motors
    assert servo.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER  # the servos' kd stays explicit, as in Python
    with pytest.raises(ValueError, match="not torque motors"):
        pd_servo_model(servo, np.arange(m.nu))
