"""The training env and ``unilegs-eval teacher`` on a model file (``--model menagerie|PATH``): the file's own model
and joint dynamics, our PD and sensors, its floor or the training terrain; bad choices refused in one line (exit 2)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

from tests.conftest import menagerie_available
from unilegs.robot import load_robot
from unilegs.training.cli import eval_main
from unilegs.training.env import LocomotionEnv
from unilegs.training.presets import load_config

MINI = Path(__file__).resolve().parents[1] / "data" / "mini_quadruped" / "mini_quadruped.xml"
GO2_TEACHER = "models/teachers/go2/model_799.pt"


@pytest.fixture(scope="module")
def mini(tmp_path_factory):
    from unilegs.robot_cli import main

    toml = tmp_path_factory.mktemp("mini") / "mini.toml"
    assert main(["import", str(MINI), "-o", str(toml)]) == 0
    return load_robot(toml)


def test_env_runs_the_file_itself(mini):
    cfg = load_config("cpu", {"env": {"num_envs": 4, "nthread": 1}, "terrain": {"kind": "flat"}})
    env = LocomotionEnv(mini, cfg, seed=0, model=str(MINI))
    builtin = LocomotionEnv(mini, cfg, seed=0)
    assert env.model.ngeom != builtin.model.ngeom  # the file's geometry, not the description's rebuild
    for _ in range(5):
        obs, _, done, _ = env.step(torch.zeros(4, mini.num_joints))
    assert np.isfinite(obs["policy"].numpy()).all() and not done.any()
    feet = env.site_xpos[:, env._feet]
    assert np.all(feet[..., 2] - env.foot_radius > -0.01)  # standing on the file's floor


def test_a_model_file_walks_the_terrain_instead_of_its_own_floor(mini):
    cfg = load_config("cpu", {"env": {"num_envs": 4, "nthread": 1}})  # mixed terrain
    env = LocomotionEnv(mini, cfg, seed=0, model=str(MINI))
    m = env.model
    world = [i for i in range(m.ngeom) if m.geom_bodyid[i] == 0]
    assert m.nhfield == 1 and [m.geom_type[i] for i in world] == [int(mujoco.mjtGeom.mjGEOM_HFIELD)]
    for _ in range(5):
        obs, _, done, _ = env.step(torch.zeros(4, mini.num_joints))
    assert np.isfinite(obs["policy"].numpy()).all() and not done.any()
    feet = env.site_xpos[:, env._feet]
    ground = env.terrain.height_at(feet[..., 0], feet[..., 1])
    assert np.all(feet[..., 2] - env.foot_radius[:, None] - ground > -0.01)  # on the height field, not sunk


def test_the_terrain_keeps_the_contact_bits_of_the_files_own_floor(mini, tmp_path):
    # the other common convention: robot geoms contype 1 / conaffinity 0, a floor with conaffinity 1
    text = MINI.read_text().replace('contype="0" conaffinity="1"', 'contype="1" conaffinity="0"')
    floor = '<geom name="ground" type="plane" size="0 0 0.05" contype="0" conaffinity="1"/>'
    scene = tmp_path / "mini_scene.xml"
    scene.write_text(text.replace("<worldbody>", f"<worldbody>\n    {floor}", 1))
    cfg = load_config("cpu", {"env": {"num_envs": 4, "nthread": 1}})  # mixed terrain
    env = LocomotionEnv(mini, cfg, seed=0, model=str(scene))
    for _ in range(25):
        env.step(torch.zeros(4, mini.num_joints))
    feet = env.site_xpos[:, env._feet]
    ground = env.terrain.height_at(feet[..., 0], feet[..., 1])
    assert np.all(feet[..., 2] - env.foot_radius[:, None] - ground > -0.01)  # it stands on the terrain


def test_eval_cli_refuses_bad_model_choices(tmp_path, capsys):
    base = ["teacher", "--robot", "go2", "--checkpoint", GO2_TEACHER]
    assert eval_main(base + ["--model", str(tmp_path / "none.xml"), "--episodes", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "none.xml" in err


@pytest.mark.skipif(not menagerie_available(), reason="MENAGERIE_ROOT not set")
def test_eval_teacher_on_menagerie_go2(tmp_path, capsys):
    out = tmp_path / "eval.json"
    rc = eval_main(
        ["teacher", "--robot", "go2", "--checkpoint", GO2_TEACHER, "--model", "menagerie", "--episodes", "1"]
        + ["--json", str(out)]
    )
    assert rc == 0, capsys.readouterr().err
    assert "model menagerie" in capsys.readouterr().out
    import json

    res = json.loads(out.read_text())
    assert res["model"] == "menagerie" and res["episodes"] == 8 and 0.0 <= res["tracking"] <= 1.0
