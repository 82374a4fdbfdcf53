"""Morphology families: variants in range and reproducible, held-out ones never trained on, the env's per-env
morphology equal to a model built from the variant, the runtime's observation equal to the env's, the family-off
rollout unchanged, and bad [family] values refused in one line."""

from __future__ import annotations

import sys
from dataclasses import fields
from pathlib import Path

import mujoco
import numpy as np
import pytest
import tomli_w

from unilegs.mjcf import build_model, home_qpos
from unilegs.robot import available_robots, load_robot, parse_robot, target_bounds
from unilegs.training import families
from unilegs.training.env import LocomotionEnv
from unilegs.training.evaluate import eval_config
from unilegs.training.families import (
    FACTORS,
    POSES,
    document,
    family_config,
    fingerprint,
    held_out_variants,
    training_variants,
)
from unilegs.training.presets import ConfigError, load_config
from unilegs.training.students import base_descriptor, joint_descriptor

REFERENCE = Path(__file__).resolve().parents[1] / "data" / "family_off"


@pytest.fixture(scope="module")
def a1():
    return load_robot("a1")


def family_cfg(count: int = 3, held: int = 2, **randomization):
    """Evaluation config (randomisation off) with the family on; ``randomization`` switches items back on."""
    cfg = eval_config("flat")
    cfg["family"].update(enabled=True, count=count, held_out_count=held)
    cfg["randomization"]["resample_on_reset"] = True
    for item, over in randomization.items():
        cfg["randomization"][item] = {**load_config("cpu")["randomization"][item], **over}
    return cfg


# ---- variants --------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("robot", available_robots())
def test_a_document_reads_back_as_the_same_robot(robot):
    desc = load_robot(robot)
    back = parse_robot(document(desc), desc.path)
    for f in fields(desc):
        if f.name not in ("menagerie", "path"):
            assert getattr(back, f.name) == getattr(desc, f.name), f.name


def test_variants_stay_in_their_ranges_and_reproduce_by_seed(a1, tmp_path):
    fc = family_config({"enabled": True, "count": 4, "held_out_count": 1})
    vs = training_variants(a1, fc)
    rng = {k: fc.range(k) for k in FACTORS + POSES}

    def inside(x, key, lo_mult=1.0, hi_mult=1.0):
        lo, hi = rng[key]
        assert lo * lo_mult - 1e-9 <= x <= hi * hi_mult + 1e-9, (key, x)

    for v in vs:
        d = v.desc
        assert d.joint_names == a1.joint_names and d.num_legs == a1.num_legs
        for leg, ref in zip(d.legs, a1.legs, strict=True):
            inside(leg.thigh_length / ref.thigh_length, "link_length")
            inside(leg.calf_length / ref.calf_length, "link_length")
            inside(np.linalg.norm(leg.hip_to_thigh) / np.linalg.norm(ref.hip_to_thigh), "link_length")
            inside(leg.foot_radius / ref.foot_radius, "foot_radius")
            inside(leg.hip_mass / ref.hip_mass, "leg_mass")
            tl, hp = rng["trunk_size"], rng["hip_position"]
            assert tl[0] * hp[0] - 1e-9 <= leg.origin[0] / ref.origin[0] <= tl[1] * hp[1] + 1e-9
            for j, rj in zip(leg.joints, ref.joints, strict=True):
                offset = (j.default - rj.default) * (np.sign(leg.origin[1]) if j.kind == "hip" else 1.0)
                inside(offset, f"{j.kind}_pose")
                assert (j.lower, j.upper, j.axis, j.torque_limit) == (rj.lower, rj.upper, rj.axis, rj.torque_limit)
                lo, hi = target_bounds(np.array(j.lower), np.array(j.upper))
                assert lo - 1e-12 <= j.action_lower <= j.default <= j.action_upper <= hi + 1e-12
        for s, s0 in zip(d.trunk_size, a1.trunk_size, strict=True):
            inside(s / s0, "trunk_size")
        inside(d.trunk_mass / a1.trunk_mass, "trunk_mass")
        inside(d.kp / a1.kp, "kp")
        inside(d.kd / a1.kd, "kd")
        assert 0.7 * a1.base_height < d.base_height < 1.3 * a1.base_height
        # the description loader reads it back from a file: it passes every check the loader makes
        path = tmp_path / f"v{v.index}.toml"
        path.write_bytes(tomli_w.dumps(document(d)).encode())
        assert fingerprint(load_robot(path)) == fingerprint(d)
    assert len({fingerprint(v.desc) for v in vs}) == 4
    families._CACHE.clear()
    again = training_variants(a1, fc)
    assert [fingerprint(v.desc) for v in again] == [fingerprint(v.desc) for v in vs]
    other = training_variants(a1, family_config({"enabled": True, "count": 4, "held_out_count": 1, "seed": 7}))
    assert not {fingerprint(v.desc) for v in other} & {fingerprint(v.desc) for v in vs}


def test_the_robots_own_parameters_give_back_the_robot(a1):
    """All factors 1, all offsets 0: the variant is the robot, stand height included (the short stand's bias is
    measured on the robot and cancels)."""
    table = {k: [1.0, 1.0] for k in FACTORS} | {k: [0.0, 0.0] for k in POSES}
    v = training_variants(a1, family_config({"enabled": True, "count": 1, "held_out_count": 0, **table}))[0]
    assert v.desc.base_height == a1.base_height
    assert fingerprint(v.desc) == fingerprint(a1)


def test_draws_the_loader_refuses_are_redrawn(a1):
    """A calf range barely wider than its action range: calf offsets of more than 0.2 rad put the default pose
    outside the joint range (the loader refuses it), 0.15-0.2 outside the action range; both are redrawn."""
    doc = document(a1)
    for leg in doc["legs"]:
        leg["ranges"]["calf"] = [-1.7, -1.3]
        leg["action_ranges"]["calf"] = [-1.65, -1.35]
    tight = parse_robot(doc, "<tight calf>")
    fc = family_config({"enabled": True, "count": 6, "held_out_count": 0, "calf_pose": [-0.3, 0.3]})
    vs = training_variants(tight, fc)
    assert sum(v.tries for v in vs) > len(vs)  # some draws were refused
    for v in vs:
        for j in v.desc.joints:
            assert j.lower <= j.default <= j.upper and j.action_lower <= j.default <= j.action_upper


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ({"count": 0}, "count"),
        ({"count": 2.5}, "count"),
        ({"held_out_count": -1}, "held_out_count"),
        ({"link_length": [1.05, 1.2]}, "link_length"),  # the robot itself must be in its family
        ({"trunk_mass": [0.0, 1.2]}, "trunk_mass"),
        ({"kp": [0.8]}, "kp"),
        ({"calf_pose": [-0.8, 0.2]}, "calf_pose"),
        ({"stand_seconds": 0.0}, "stand_seconds"),
        ({"enabled": "yes"}, "enabled"),
        ({"cont": 3}, "cont"),
    ],
)
def test_bad_family_values_are_one_line_errors(table, key):
    with pytest.raises(ConfigError) as e:
        load_config("cpu", {"family": table})
    assert key in str(e.value) and "\n" not in str(e.value)


def test_a_bad_family_writes_no_run(tmp_path):
    from unilegs.training.train import train

    with pytest.raises(ConfigError, match="count"):
        train("a1", out=tmp_path / "run", overrides={"family": {"enabled": True, "count": 0}})
    assert not (tmp_path / "run").exists()


# ---- held-out variants -----------------------------------------------------------------------------------------------
def test_held_out_variants_never_enter_training(a1, monkeypatch):
    fc = family_config({"enabled": True, "count": 6, "held_out_count": 3, "seed": 5, "held_out_seed": 5})
    held = {fingerprint(v.desc) for v in held_out_variants(a1, fc)}
    train = {fingerprint(v.desc) for v in training_variants(a1, fc)}
    assert len(held) == 3 and len(train) == 6 and not held & train  # same seed, other stream
    cfg = family_cfg(count=6, held=3)
    cfg["family"].update(seed=5, held_out_seed=5)
    env = LocomotionEnv(a1, cfg, num_envs=4)
    assert not {fingerprint(d) for d in env.morph.variants} & held
    # even on the same random stream (a mistake one day), the training set skips every held-out draw
    monkeypatch.setattr(families, "HELD_OUT_STREAM", families.TRAIN_STREAM)
    monkeypatch.setattr(families, "_CACHE", {})
    held = {fingerprint(v.desc) for v in held_out_variants(a1, fc)}
    train_vs = training_variants(a1, fc)
    assert not held & {fingerprint(v.desc) for v in train_vs}
    assert all(v.tries == 2 for v in train_vs[:3])  # the first draw of each was a held-out variant


# ---- the env --------------------------------------------------------------------------------------------------------
def feet_at_home(model: mujoco.MjModel, desc) -> tuple[np.ndarray, np.ndarray]:
    data = mujoco.MjData(model)
    data.qpos[:] = home_qpos(desc, model)
    mujoco.mj_forward(model, data)
    return data.qpos.copy(), data.site_xpos[[model.site(leg.foot_name).id for leg in desc.legs]].copy()


def check_env_matches_variants(env: LocomotionEnv) -> None:
    b = env.batch
    qpos_live, qvel_live, ctrl_live = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
    rng = np.random.default_rng(0)
    for i in range(env.num_envs):
        v = env.morph.variants[env.variant[i]]
        model = build_model(v)
        qpos, want = feet_at_home(model, v)
        env.set_state([i], qpos[None], np.zeros((1, model.nv)))
        np.testing.assert_allclose(env.site_xpos[i][env._feet], want, rtol=0, atol=1e-9)
        for name in ("body_mass", "body_inertia", "body_pos", "body_ipos", "body_subtreemass", "dof_invweight0"):
            np.testing.assert_allclose(getattr(b.get_model(i), name), getattr(model, name), rtol=0, atol=1e-12)
        # and it moves as that model does: 100 physics steps of random torques, landing included
        data = mujoco.MjData(model)
        data.qpos[:] = qpos
        mujoco.mj_forward(model, data)
        for _ in range(100):
            u = rng.uniform(-5, 5, model.nu)
            ctrl_live[i], data.ctrl[:] = u, u
            b.step([i])
            mujoco.mj_step(model, data)
        np.testing.assert_allclose(qpos_live[i], data.qpos, rtol=0, atol=1e-9)
        qvel_live[i] = 0.0


def test_env_kinematics_and_dynamics_per_env_equal_the_variants_model(a1):
    env = LocomotionEnv(a1, family_cfg(count=3), num_envs=6, seed=1)
    assert len(set(env.variant.tolist())) > 1
    check_env_matches_variants(env)
    before = env.variant.copy()
    env._reset_envs(np.arange(6))  # resets redraw the variants ...
    assert not np.array_equal(before, env.variant)
    check_env_matches_variants(env)  # ... and the slots follow


def test_env_per_env_arrays_and_descriptors_follow_the_variant(a1):
    off = LocomotionEnv(a1, eval_config("flat"), num_envs=4)
    env = LocomotionEnv(a1, family_cfg(count=3), num_envs=4)
    base, joints = env.variant_descriptors()
    for i in range(4):
        v = env.morph.variants[env.variant[i]]
        np.testing.assert_array_equal(joints[i], joint_descriptor(v))
        np.testing.assert_array_equal(base[i], base_descriptor(v))
        np.testing.assert_array_equal(env.default_pose[i], v.default_pose)
        np.testing.assert_array_equal(env.env_mapping.q_center[i], v.q_center)
        np.testing.assert_array_equal(env.env_mapping.q_range[i], v.q_range)
        assert env.base_height[i] == v.base_height and env.kp[i, 0] == v.kp and env.kd[i, 0] == v.kd
        np.testing.assert_array_equal(env.foot_radius[i], [leg.foot_radius for leg in v.legs])
    # off: the robot's own; the critic of a family env also sees each env's descriptors
    np.testing.assert_array_equal(off.variant_descriptors()[1][0], joint_descriptor(a1))
    extra = env.obs_dims["critic"] - off.obs_dims["critic"]
    assert extra == base.shape[1] + joints.shape[1] * joints.shape[2]
    assert env.obs_dims["policy"] == off.obs_dims["policy"]


def test_randomisation_scales_from_each_envs_variant(a1):
    cfg = family_cfg(count=3, link_mass={"enabled": True}, com_offset={"enabled": True})
    env = LocomotionEnv(a1, cfg, num_envs=6, seed=2)
    r, trunk = env.randomizer, env.randomizer.trunk
    for i in range(6):
        model = build_model(env.morph.variants[env.variant[i]])
        got = env.batch.get_model(i)
        mass = model.body_mass * r.mass_scale[i]
        mass[trunk] += r.trunk_added[i]
        np.testing.assert_allclose(got.body_mass, mass, rtol=1e-12)
        np.testing.assert_allclose(got.body_ipos[trunk], model.body_ipos[trunk] + r.com_offset[i], rtol=0, atol=1e-12)


def test_runtime_observation_for_a_variant_equals_the_env(a1):
    """tests/runtime/test_obs_equivalence.py, with each env's variant as the runtime's robot description."""
    from unilegs.hal.sim import SimHal
    from unilegs.runtime.loop import ControlLoop

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "runtime"))
    from test_obs_equivalence import random_state

    env = LocomotionEnv(a1, family_cfg(count=3), num_envs=3, seed=4)
    rng = np.random.default_rng(0)
    for i in range(env.num_envs):
        v = env.morph.variants[env.variant[i]]
        hal = SimHal(v, realtime=False)
        hal.open()
        loop = ControlLoop(hal, v, None, None, hal.clock, log=lambda *_: None)
        for _ in range(3):
            qpos, qvel = random_state(hal.robot.model, v, rng)
            cmd, prev = rng.uniform(-0.5, 0.5, 3), rng.uniform(-1, 1, v.num_joints)
            env.set_state([i], qpos[None], qvel[None])
            env.set_commands([i], cmd[None])
            env.set_prev_action([i], prev[None])
            sim = hal.robot
            sim.data.qpos[:], sim.data.qvel[:] = qpos, qvel
            mujoco.mj_forward(sim.model, sim.data)
            loop._prev_action = prev
            np.testing.assert_allclose(
                loop.observation_frame(sim.state(), cmd), env.actor_frame()[i], rtol=0, atol=1e-9
            )
        hal.close()


def test_family_off_rollout_is_unchanged():
    """The rollout recorded before families existed (tests/data/family_off/make_reference.py), bit for bit."""
    sys.path.insert(0, str(REFERENCE))
    from make_reference import rollout

    ref = np.load(REFERENCE / "rollout.npz")
    got = rollout()
    for key in ("rewards", "dones", "policy", "critic"):
        np.testing.assert_array_equal(got[key], ref[key], err_msg=key)
    assert str(got["obs_sha256"]) == str(ref["obs_sha256"])  # every step's observations, not only the last
