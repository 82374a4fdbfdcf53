"""Sim-to-real randomisation: every item changes the simulated model per env within its range, reproducibly by seed;
latencies delay targets and observations by the drawn number of physics steps; evaluation's fixed dynamics."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from unilegs.contract import pd_torque
from unilegs.robot import load_robot
from unilegs.training.env import LocomotionEnv
from unilegs.training.evaluate import eval_config
from unilegs.training.presets import load_config

N = 16


@pytest.fixture(scope="module")
def go2():
    return load_robot("go2")


def cfg_flat(**rnd):
    cfg = load_config("cpu", {"env": {"num_envs": N, "nthread": 1}, "terrain": {"kind": "flat"}})
    for k, v in rnd.items():
        cfg["randomization"][k].update(v)
    return cfg


def drawn(env: LocomotionEnv) -> dict[str, np.ndarray]:
    """What each item wrote into the simulations (model fields) or into the env's PD / sensor path."""
    r, b, dofs = env.randomizer, env.batch, env._vidx
    return {
        "ground_friction": b.expanded("geom_friction")[:, r.floor, 0].copy(),
        "link_mass": b.expanded("body_mass")[:, r.trunk].copy(),
        "joint_friction": b.expanded("dof_frictionloss")[:, dofs].copy(),
        "joint_damping": b.expanded("dof_damping")[:, dofs].copy(),
        "armature": b.expanded("dof_armature")[:, dofs].copy(),
        "com_offset": b.expanded("body_ipos")[:, r.trunk].copy(),
        "contact": b.expanded("geom_solref")[:, r.floor].copy(),
        "actuator_strength": r.strength.copy(),
        "kp_scale": r.kp_scale.copy(),
        "kd_scale": r.kd_scale.copy(),
        "joint_offset": r.joint_offset.copy(),
        "action_latency": r.action_latency.copy(),
        "obs_latency": r.obs_latency.copy(),
    }


def test_every_item_changes_the_model_per_env_within_its_range(go2):
    cfg = cfg_flat()
    rc = cfg["randomization"]
    env = LocomotionEnv(go2, cfg, seed=3)
    d = drawn(env)
    for name, v in d.items():
        rows = v.reshape(N, -1)
        assert len(np.unique(rows, axis=0)) > 1, f"{name} is the same in every env"
    for name, key in (("joint_friction", "range"), ("joint_damping", "range"), ("armature", "range")):
        lo, hi = rc[name][key]
        assert d[name].min() >= lo and d[name].max() <= hi, name
    assert d["joint_damping"].max() - d["joint_damping"].min() > 1.0  # spans the 0.1 .. 2.5 N m s / rad range
    for name, key in (
        ("actuator_strength", ("actuator_strength", "scale")),
        ("kp_scale", ("pd_gains", "kp_scale")),
        ("kd_scale", ("pd_gains", "kd_scale")),
    ):
        lo, hi = rc[key[0]][key[1]]
        assert d[name].min() >= lo and d[name].max() <= hi, name
    off = d["com_offset"] - env.model.body_ipos[env.randomizer.trunk]
    assert np.all(np.abs(off) <= np.asarray(rc["com_offset"]["max"]) + 1e-12)
    assert np.abs(d["joint_offset"]).max() <= rc["joint_offset"]["max"]
    assert set(d["action_latency"]) <= set(range(5)) and len(set(d["action_latency"])) > 2  # 0-20 ms at 200 Hz
    assert set(d["obs_latency"]) <= set(range(3))  # 0-10 ms
    np.testing.assert_allclose(env.randomizer.damping[:, 0], d["joint_damping"][:, 0])
    # reproducible by seed, different with another seed
    same, other = drawn(LocomotionEnv(go2, cfg, seed=3)), drawn(LocomotionEnv(go2, cfg, seed=4))
    for name in d:
        np.testing.assert_array_equal(same[name], d[name], err_msg=name)
    assert any(not np.array_equal(other[name], d[name]) for name in d)


def test_joint_damping_is_log_uniform_and_bad_distributions_are_refused(go2):
    cfg = load_config("cpu", {"env": {"num_envs": 256, "nthread": 1}, "terrain": {"kind": "flat"}})
    damping = drawn(LocomotionEnv(go2, cfg, seed=5))["joint_damping"]
    lo, hi = cfg["randomization"]["joint_damping"]["range"]
    # log-uniform: half the draws below the geometric mean (0.5); uniform would put 17 % there
    assert 0.45 < np.mean(damping < np.sqrt(lo * hi)) < 0.55
    cfg["randomization"]["joint_damping"]["distribution"] = "gaussian"
    with pytest.raises(ValueError, match="choose one of uniform, log_uniform"):
        LocomotionEnv(go2, cfg, seed=5)
    cfg["randomization"]["joint_damping"].update(distribution="log_uniform", range=[0.0, 2.5])
    with pytest.raises(ValueError, match="must be positive"):
        LocomotionEnv(go2, cfg, seed=5)


def test_critic_sees_the_parameters_and_the_actor_does_not(go2):
    env = LocomotionEnv(go2, cfg_flat(), seed=0)
    priv = env.randomizer.privileged()
    assert priv.shape == (N, 11 + 4 * go2.num_joints)
    critic, policy = env.get_observations()["critic"].numpy(), env.get_observations()["policy"].numpy()
    np.testing.assert_allclose(critic[:, -priv.shape[1] :], priv.astype(np.float32))
    assert policy.shape[1] == env.layout.size  # the contract's observation, nothing more


def record_substeps(env: LocomotionEnv) -> list[dict]:
    """Wrap the batch's step: the torque, joint state and targets the PD saw before each physics step."""
    seen, step = [], env.batch.step

    def spy(*a, **k):
        seen.append(
            {
                "ctrl": env.ctrl[:, env._aidx].copy(),
                "q": env.qpos[:, env._qidx].copy(),
                "dq": env.qvel[:, env._vidx].copy(),
            }
        )
        return step(*a, **k)

    env.batch.step = spy
    return seen


def test_action_latency_delays_the_new_target_by_the_drawn_physics_steps(go2):
    cfg = eval_config("flat")
    env = LocomotionEnv(go2, cfg, num_envs=5, seed=0)
    r = env.randomizer
    r.action_latency[:] = np.arange(5)  # 0 .. 4 physics steps (0 .. 20 ms)
    env.step(torch.zeros(5, go2.num_joints))
    held = env.prev_targets.copy()
    seen = record_substeps(env)
    env.step(torch.full((5, go2.num_joints), 0.5))
    new = env.prev_targets
    assert len(seen) == env.decimation  # one step call per physics step, each recorded
    assert np.abs(new - held).max() > 0.1
    kp, kd = env.kp * r.kp_scale, env.kd * r.kd_scale
    for j, s in enumerate(seen):
        for i in range(5):
            target = held[i] if j < r.action_latency[i] else new[i]
            want = r.strength[i] * pd_torque(
                target, s["q"][i] + r.joint_offset[i], s["dq"][i], kp[i], kd[i], env.torque_limit
            )
            np.testing.assert_allclose(s["ctrl"][i], want, atol=1e-12, err_msg=f"env {i} substep {j}")


def test_observation_latency_reads_the_state_of_l_physics_steps_ago(go2):
    env = LocomotionEnv(go2, eval_config("flat"), num_envs=3, seed=0)
    env.randomizer.obs_latency[:] = [0, 1, 2]
    env.step(torch.zeros(3, go2.num_joints))
    seen = record_substeps(env)
    obs, *_ = env.step(torch.full((3, go2.num_joints), 0.3))
    sl = env.layout.slices()["joint_pos"]
    newest = obs["policy"].numpy()[:, -env.layout.frame_size :]
    q_now = env.qpos[:, env._qidx]
    np.testing.assert_allclose(newest[0, sl], (q_now[0] - go2.default_pose), atol=1e-6)  # L = 0: now
    for i, lag in ((1, 1), (2, 2)):  # L physics steps ago: the state before the last L substeps
        q_then = seen[len(seen) - lag]["q"][i]
        np.testing.assert_allclose(newest[i, sl], q_then - go2.default_pose, atol=1e-6)
        assert np.abs(q_then - q_now[i]).max() > 1e-4


def test_evaluation_dynamics_and_latency_are_fixed_for_every_env(go2):
    cfg = eval_config("flat", dynamics="menagerie-like", latency_ms=20.0)
    env = LocomotionEnv(go2, cfg, num_envs=4, seed=0)
    d = drawn_fields(env)
    np.testing.assert_allclose(d["damping"], 2.0)
    np.testing.assert_allclose(d["armature"], 0.01)
    np.testing.assert_allclose(d["frictionloss"], 0.2)
    assert np.all(env.randomizer.action_latency == 4) and np.all(env.randomizer.obs_latency == 0)
    assert not env.randomizer.noisy and np.all(env.randomizer.kp_scale == 1.0)
    with pytest.raises(ValueError, match="dynamics"):
        eval_config("flat", dynamics="stiff")
    with pytest.raises(ValueError, match="latency"):
        eval_config("flat", latency_ms=float("nan"))


def drawn_fields(env: LocomotionEnv) -> dict[str, np.ndarray]:
    b, dofs = env.batch, env._vidx
    return {k: b.expanded(f"dof_{k}")[:, dofs] for k in ("damping", "armature", "frictionloss")}
