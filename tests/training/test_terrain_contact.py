"""Feet stay on top of the height field: stiff enough ground contact and spawns with the feet above the ground.

Before both fixes the flat Go2 teacher sank through flat height-field tiles (its feet trapped between prisms) and fell
on every terrain type, while it walked on the plane.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from unilegs.mjcf import FLOOR_TIMECONST_STEPS, build_model
from unilegs.robot import load_robot
from unilegs.training.env import SPAWN_CLEARANCE, LocomotionEnv
from unilegs.training.evaluate import load_teacher
from unilegs.training.presets import load_config

FLAT_TILES = {"flat": 1.0, "slope_up": 0, "slope_down": 0, "stairs_up": 0, "stairs_down": 0, "rough": 0, "gaps": 0}


def _quiet(cfg: dict) -> dict:
    for value in cfg["randomization"].values():
        if isinstance(value, dict) and "enabled" in value:
            value["enabled"] = False
    return cfg


def test_floor_contact_time_constant_is_two_physics_steps() -> None:
    m = build_model(load_robot("go2"))
    assert m.geom_solref[m.geom("floor").id, 0] == pytest.approx(FLOOR_TIMECONST_STEPS * m.opt.timestep)


@pytest.mark.parametrize("robot", ["aliengo", "anymal", "hexapod"])
def test_resets_put_the_lowest_foot_just_above_the_ground(robot: str) -> None:
    cfg = load_config("cpu", {"terrain": {"kind": "mixed", "proportions": FLAT_TILES}})
    env = LocomotionEnv(load_robot(robot), cfg, num_envs=16, seed=3)
    feet = env.site_xpos[:, env._feet]
    bottom = (feet[..., 2] - env.foot_radius - env.terrain.height_at(feet[..., 0], feet[..., 1])).min(axis=1)
    np.testing.assert_allclose(bottom, SPAWN_CLEARANCE, atol=1e-9)


def test_flat_teacher_walks_on_height_field_as_on_the_plane() -> None:
    desc, act, _ = load_teacher("models/teachers/go2/model_799.pt")
    cfg = _quiet(load_config("cpu", {"terrain": {"kind": "mixed", "curriculum": False, "proportions": FLAT_TILES}}))
    env = LocomotionEnv(desc, cfg, num_envs=32, seed=1)
    obs = env.get_observations()["policy"].numpy()
    falls, deepest = 0, 0.0
    for _ in range(200):
        out, _, done, extras = env.step(torch.from_numpy(act(obs)))
        obs = out["policy"].numpy()
        falls += int((done - extras["time_outs"]).sum())
        deepest = max(deepest, float((env.foot_radius - env.site_xpos[:, env._feet, 2]).max()))  # ground: z = 0
    assert falls == 0
    assert deepest < desc.legs[0].foot_radius  # the sphere's centre never goes below the surface
