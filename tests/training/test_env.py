"""LocomotionEnv: shapes, determinism, the contract's observation, resets, terminations and time-outs."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from unilegs.contract import ObservationLayout, initial_action, observation_frame
from unilegs.hal.sim import SimRobot
from unilegs.mjcf import home_qpos
from unilegs.robot import load_robot
from unilegs.training.env import LocomotionEnv, quat_rotate_inverse
from unilegs.training.presets import load_config


@pytest.fixture(scope="module")
def go2():
    return load_robot("go2")


def small_cfg(**over):
    cfg = load_config("cpu", {"env": {"num_envs": 8, "nthread": 1}, "terrain": {"kind": "flat"}})
    for k, v in over.items():
        cfg[k].update(v)
    return cfg


def rollout(env: LocomotionEnv, steps: int, seed: int = 1):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        a = torch.from_numpy(rng.normal(0, 0.5, (env.num_envs, env.num_actions)).astype(np.float32))
        obs, r, d, ex = env.step(a)
        out.append((obs["policy"].numpy().copy(), obs["critic"].numpy().copy(), r.numpy().copy(), d.numpy().copy()))
    return out


def test_shapes_and_groups(go2):
    env = LocomotionEnv(go2, small_cfg())
    obs = env.get_observations()
    layout = ObservationLayout(go2.num_joints)
    assert obs["policy"].shape == (8, layout.size) == (8, 225)
    f = layout.frame_size
    assert obs["critic"].shape[0] == 8 and obs["critic"].shape[1] > f
    assert torch.equal(obs["critic"][:, :f], obs["policy"][:, -f:])  # the preset's critic: the newest actor frame
    assert env.max_episode_length == 1000 and env.decimation == 4
    o, r, d, ex = env.step(torch.zeros(8, 12))
    assert r.shape == (8,) and d.shape == (8,) and ex["time_outs"].shape == (8,)
    assert all(k.startswith(("reward/", "metrics/", "terrain/")) for k in ex["log"])
    assert "reward/lin_vel_tracking" in ex["log"] and "reward/power_distribution" in ex["log"]


def test_critic_frames_selects_the_newest_actor_frames(go2):
    layout = ObservationLayout(go2.num_joints)
    whole = LocomotionEnv(go2, small_cfg(env={"critic_frames": 0}), seed=3)
    two = LocomotionEnv(go2, small_cfg(env={"critic_frames": 2}), seed=3)
    for _ in range(3):  # after a few steps the history's frames differ from one another
        a = torch.full((8, 12), 0.3)
        ow, _, _, _ = whole.step(a)
        o2, _, _, _ = two.step(a)
    f, privileged = layout.frame_size, ow["critic"].shape[1] - layout.size
    assert torch.equal(ow["critic"][:, : layout.size], ow["policy"])  # 0: the whole history
    assert o2["critic"].shape[1] == 2 * f + privileged
    assert torch.equal(o2["critic"][:, : 2 * f], o2["policy"][:, -2 * f :])  # oldest first, as the history
    assert not torch.equal(o2["policy"][:, -2 * f : -f], o2["policy"][:, -f:])
    assert torch.equal(o2["critic"][:, 2 * f :], ow["critic"][:, layout.size :])  # the privileged part unchanged


def test_same_seed_same_rollout_other_seed_differs(go2):
    cfg = small_cfg()
    a = rollout(LocomotionEnv(go2, cfg, seed=3), 30)
    b = rollout(LocomotionEnv(go2, cfg, seed=3), 30)
    c = rollout(LocomotionEnv(go2, cfg, seed=4), 30)
    for x, y in zip(a, b, strict=True):
        for u, v in zip(x, y, strict=True):
            np.testing.assert_array_equal(u, v)
    assert not np.array_equal(a[-1][1], c[-1][1])


def test_actor_frame_equals_the_sim_hal(go2):
    """The same MuJoCo state gives the same frame through the env and through SimRobot (the runtime's HAL), with the
    sensor randomisation (noise, encoder offsets, latency) off as in evaluation."""
    from unilegs.training.evaluate import eval_config

    env = LocomotionEnv(go2, eval_config("flat"), num_envs=8)
    sim = SimRobot(go2)
    rng = np.random.default_rng(0)
    qpos = home_qpos(go2, sim.model)
    qpos[3:7] = [0.96, 0.1, -0.2, 0.15]
    qpos[3:7] /= np.linalg.norm(qpos[3:7])
    qpos[7:] += rng.uniform(-0.2, 0.2, 12)
    qvel = rng.uniform(-1, 1, sim.model.nv)
    cmd, prev = np.array([0.4, -0.1, 0.3]), rng.uniform(-1, 1, 12)
    env.set_state([2], qpos[None], qvel[None])
    env.set_commands([2], cmd[None])
    env.set_prev_action([2], prev[None])
    sim.reset(qpos)
    sim.data.qvel[:] = qvel
    import mujoco

    mujoco.mj_forward(sim.model, sim.data)
    s = sim.state()
    expect = observation_frame(s.gyro, s.quat, cmd, s.q, s.dq, prev, go2.default_pose)
    np.testing.assert_allclose(env.actor_frame()[2], expect, atol=1e-9)
    # and the history of that env restarted from it (all H slots), oldest first
    hist = env.get_observations()["policy"][2].numpy().reshape(5, -1)
    np.testing.assert_allclose(hist, np.tile(expect, (5, 1)), atol=1e-5)


def test_reset_fills_history_and_initial_action(go2):
    env = LocomotionEnv(go2, small_cfg())
    frames = env.get_observations()["policy"].numpy().reshape(8, 5, -1)
    assert np.all(frames == frames[:, :1])  # every slot holds the first frame
    sl = env.layout.slices()["prev_action"]
    np.testing.assert_allclose(frames[:, -1, sl], np.tile(initial_action(go2), (8, 1)), atol=1e-6)
    env.step(torch.zeros(8, 12))
    frames = env.get_observations()["policy"].numpy().reshape(8, 5, -1)
    np.testing.assert_allclose(frames[:, -1, sl], 0.0, atol=1e-6)  # newest: the action just applied
    assert not np.allclose(frames[:, -1], frames[:, 0])


def test_fall_by_tilt_and_height_resets(go2):
    env = LocomotionEnv(go2, small_cfg(randomization={"push": {"enabled": False}}))
    qpos = np.tile(env.home, (2, 1))
    qpos[0, 3:7] = [np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0]  # rolled 90 deg: up-vector z = 0 < 0.3
    fold = go2.default_pose.copy()  # legs folded up (thighs back, calves in): the trunk lies on the ground
    fold[1::3], fold[2::3] = go2.joint_upper[1::3] - 0.1, go2.joint_lower[2::3] + 0.1
    qpos[1, env._qidx] = fold
    qpos[1, 2] = 0.08  # trunk far below 0.4 x 0.31 m
    env.set_state([0, 1], qpos, np.zeros((2, env.model.nv)))
    env.episode_length_buf[:] = 10
    _, _, done, ex = env.step(torch.zeros(8, 12))
    assert done[0] == 1 and done[1] == 1 and ex["time_outs"][0] == 0 and ex["time_outs"][1] == 0
    assert not done[2:].any()
    assert env.episode_length_buf[0] == 0 and env.episode_length_buf[2] == 11
    w, x, y, z = env.qpos[0, 3:7]
    assert env.qpos[0, 2] > 0.25 and 1 - 2 * (x * x + y * y) > 0.99  # reset: upright (any heading) at the stand height


def test_timeouts(go2):
    env = LocomotionEnv(go2, small_cfg())
    env.episode_length_buf[:] = env.max_episode_length - 1
    env.episode_length_buf[3] = 5
    qpos = env.home.copy()
    qpos[:3] = env.qpos[7, :3]
    qpos[3:7] = [np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0]  # env 7 falls on its last step: a fall, not a time-out
    env.set_state([7], qpos[None], np.zeros((1, env.model.nv)))
    _, _, done, ex = env.step(torch.zeros(8, 12))
    to = ex["time_outs"].numpy()
    assert to[3] == 0 and done[3] == 0
    assert to[7] == 0 and done[7] == 1
    assert np.all(to[[0, 1, 2, 4, 5, 6]] == 1) and np.all(done.numpy()[to > 0] == 1)
    assert np.all(env.episode_length_buf.numpy()[to > 0] == 0)


def test_domain_randomization_per_env(go2):
    env = LocomotionEnv(go2, small_cfg())
    fr = env.batch.expanded("geom_friction")[:, env.randomizer.floor, 0]
    assert len(np.unique(fr)) == 8 and fr.min() >= 0.4 and fr.max() <= 1.25
    np.testing.assert_allclose(fr, env.randomizer.friction)
    mass = env.batch.expanded("body_mass")[:, env.randomizer.trunk]
    assert len(np.unique(mass)) == 8
    items = [k for k, v in load_config("cpu")["randomization"].items() if isinstance(v, dict) and "enabled" in v]
    env2 = LocomotionEnv(go2, small_cfg(randomization={k: {"enabled": False} for k in items}))
    assert env2.batch.expanded("geom_friction") is None and np.all(env2.randomizer.strength == 1.0)
    assert env.randomizer.noisy and not env2.randomizer.noisy  # the cpu preset trains with observation noise


def test_quat_rotate_inverse():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(5, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    v = rng.normal(size=(5, 3))
    import mujoco

    for i in range(5):
        m = np.zeros(9)
        mujoco.mju_quat2Mat(m, q[i])
        np.testing.assert_allclose(quat_rotate_inverse(q[i : i + 1], v[i : i + 1])[0], m.reshape(3, 3).T @ v[i])


def test_octopod_and_rough_terrain_step():
    desc = load_robot("octopod")
    cfg = load_config(
        "cpu",
        {
            "env": {"num_envs": 4, "nthread": 1},
            "terrain": {
                "kind": "mixed",
                "tile_size": 3.0,
                "num_levels": 3,
                "num_cols": 7,
                "border": 1.0,
                "resolution": 0.1,
            },
        },
    )
    env = LocomotionEnv(desc, cfg)
    assert env.get_observations()["policy"].shape == (4, 5 * (9 + 3 * 24))
    for _ in range(5):
        obs, r, d, _ = env.step(torch.zeros(4, 24))
    assert torch.isfinite(obs["critic"]).all() and torch.isfinite(r).all()


def test_targets_move_at_most_the_runtime_step_per_tick():
    """The env applies the runtime's per-tick target clamp, so a teacher learns under the deployed limit."""
    from unilegs.contract import MAX_TARGET_STEP
    from unilegs.training.evaluate import eval_config

    desc = load_robot("go2")
    env = LocomotionEnv(desc, eval_config("flat"), num_envs=2, seed=0)
    start = env.prev_targets.copy()
    env.step(torch.ones(2, desc.num_joints))
    np.testing.assert_allclose(np.abs(env.prev_targets - start).max(), MAX_TARGET_STEP)
    far = env.mapping.to_targets(np.ones(desc.num_joints))
    for _ in range(20):
        env.step(torch.ones(2, desc.num_joints))
    np.testing.assert_allclose(env.prev_targets[0], far)  # it gets there, a step at a time
