"""Terrain tiles, the height query against MuJoCo's own height field, and the curriculum rule."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from unilegs.mjcf import build_model
from unilegs.robot import load_robot
from unilegs.training.presets import load_config
from unilegs.training.terrain import DIFFICULTY, Curriculum, build_terrain, column_types, fixed_difficulty, make_tile


def tcfg(**over):
    cfg = load_config("cpu")["terrain"]
    cfg.update(
        {"tile_size": 4.0, "num_levels": 3, "num_cols": 7, "border": 1.0, "resolution": 0.05, "kind": "mixed", **over}
    )
    return cfg


def test_tiles():
    cfg, rng = tcfg(), np.random.default_rng(0)
    n, leg = 80, 0.4  # 4 m tile at 0.05 m
    up = make_tile("slope_up", 1.0, n, cfg, leg, rng)
    grad = np.abs(np.diff(up[n // 2, : n // 4])) / 0.05  # left ramp of the middle row
    np.testing.assert_allclose(grad, np.tan(np.radians(25.0)), rtol=1e-6)
    easy = make_tile("slope_up", 0.0, n, cfg, leg, rng)
    assert np.isclose(np.abs(np.diff(easy[n // 2, : n // 4])).max() / 0.05, np.tan(np.radians(5.0)))
    down = make_tile("stairs_down", 0.5, n, cfg, leg, rng)
    steps = np.unique(np.round(down[n // 2], 9))
    np.testing.assert_allclose(np.diff(steps), 0.2 * leg)  # step height 0.1 + 0.5 (0.3 - 0.1) = 0.2 x leg
    gaps = make_tile("gaps", 1.0, n, cfg, leg, rng)
    assert gaps.min() == -1.0 and gaps[n // 2, n // 2] == 0.0 and gaps[0, 0] == 0.0
    rough = make_tile("rough", 1.0, n, cfg, leg, rng)
    assert 0.05 < np.abs(rough).max() <= 0.06 and rough[n // 2, n // 2] == 0.0
    for kind in ("slope_up", "stairs_up", "rough"):  # every tile meets its neighbours at height 0 on the border
        assert np.abs(make_tile(kind, 1.0, n, cfg, leg, rng)[0]).max() < 0.07


def test_column_types_follow_proportions():
    cols = column_types(tcfg(num_cols=10))
    assert len(cols) == 10 and cols.count("stairs_up") == 2 and cols.count("flat") == 1
    assert column_types(tcfg(kind="rough")) == ["rough"] * 7


def test_height_query_matches_mujoco_height_field():
    desc = load_robot("go2")
    grid = build_terrain(tcfg(), desc.leg_length, np.random.default_rng(0))
    model = build_model(desc, grid.field)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    rng = np.random.default_rng(1)
    xy = rng.uniform(-grid.field.size / 2 + 0.5, grid.field.size / 2 - 0.5, size=(300, 2))
    floor = model.geom("floor").id
    geomid = np.zeros(1, np.int32)
    errs = []
    for x, y in xy:
        d = mujoco.mj_ray(model, data, np.array([x, y, 5.0]), np.array([0, 0, -1.0]), None, 1, -1, geomid)
        assert geomid[0] == floor
        errs.append(abs((5.0 - d) - grid.height_at(np.array(x), np.array(y))))
    errs = np.array(errs)
    assert np.mean(errs < 1e-3) > 0.95 and errs.max() < 0.01  # bilinear vs triangles: off only at step edges
    # tile centres are the spawn platforms
    c = grid.centers[1, 3]
    assert abs(grid.height_at(c[0], c[1]) - grid.platform_z[1, 3]) < 1e-9


def test_curriculum_rule():
    grid = build_terrain(tcfg(), 0.4, np.random.default_rng(0))
    cur = Curriculum(grid, tcfg(max_init_level=0), 4, np.random.default_rng(0))
    assert np.all(cur.levels == 0)
    ids = np.arange(4)
    cur.levels[:] = [1, 1, 1, 2]
    # progress along the commands: >= 0.7 x the path (up), < 0.4 x (down), in between (stay), up from the top (random)
    cur.update(ids, walked=np.array([4.0, 1.0, 3.0, 9.0]), commanded=np.array([5.0, 5.0, 5.0, 10.0]))
    assert list(cur.levels[:3]) == [2, 0, 1] and 0 <= cur.levels[3] < 3
    # a standing episode (commanded path < 1.5 m) moves neither way, however little it walked
    cur.levels[:] = [1, 1, 1, 1]
    cur.update(ids, walked=np.array([0.0, 1.2, -0.3, 0.0]), commanded=np.array([0.0, 1.2, 1.0, 1.4]))
    assert list(cur.levels) == [1, 1, 1, 1]
    sp = cur.spawn(ids)
    assert sp.shape == (4, 3) and np.all(np.abs(sp[:, :2] - grid.centers[cur.levels, cur.cols]) <= 0.5 + 1e-9)


def test_type_at_names_the_tile_under_a_point():
    grid = build_terrain(tcfg(), 0.4, np.random.default_rng(0))
    c = grid.centers  # (levels, cols, 2)
    half = grid.tile_size / 2
    x = np.array([c[0, 0, 0], c[2, 2, 0] + 0.9 * half, c[-1, -1, 0], c[0, 0, 0] - half - 0.1, c[0, 1, 0]])
    y = np.array([c[0, 0, 1], c[2, 2, 1] - 0.9 * half, c[-1, -1, 1], c[0, 0, 1], c[0, 1, 1] - half - 1e-3])
    t = grid.col_types
    assert grid.type_at(x, y) == [t[0], t[2], t[-1], "border", t[0]]  # the last: just across the edge of column 1
    assert build_terrain(tcfg(kind="flat"), 0.4, np.random.default_rng(0)).type_at(x[:2], y[:2]) == ["flat"] * 2
    assert grid.type_at(np.array([np.nan, c[0, 0, 0]]), np.array([0.0, np.inf])) == ["non-finite"] * 2


def test_flat_is_a_plane():
    grid = build_terrain(tcfg(kind="flat"), 0.4, np.random.default_rng(0))
    assert grid.field is None and np.all(grid.height_at(np.ones(3), np.zeros(3)) == 0)


def test_curriculum_moves_down_after_a_fall_even_when_far():
    grid = build_terrain(tcfg(), 0.4, np.random.default_rng(0))
    cur = Curriculum(grid, tcfg(max_init_level=0), 3, np.random.default_rng(0))
    cur.levels[:] = [1, 1, 1]
    cur.update(
        np.arange(3),
        walked=np.array([4.0, 4.0, 0.0]),
        commanded=np.array([5.0, 5.0, 0.0]),
        fell=np.array([False, True, True]),  # a fall moves down even after walking well, and when standing
    )
    assert list(cur.levels) == [2, 0, 0]


def test_env_curriculum_levels_go_up_and_down():
    """Through the env: a reset after walking its commands moves an env up, a fall moves it down (level logged)."""
    import torch

    from unilegs.training.env import LocomotionEnv

    desc = load_robot("go2")
    cfg = load_config("cpu", {"env": {"num_envs": 2, "nthread": 1}})
    cfg["terrain"].update({"tile_size": 4.0, "num_levels": 5, "num_cols": 7, "border": 1.0, "max_init_level": 0})
    env = LocomotionEnv(desc, cfg, seed=0)
    env.curriculum.levels[:] = 2
    env.episode_progress[0], env.episode_commanded[0] = 5.0, 6.0  # env 0 walked 5 of its 6 commanded metres
    qpos = env.qpos.copy()
    qpos[1, 3:7] = [np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0]  # env 1 rolled 90 deg: a fall
    env.set_state([1], qpos[1:2], np.zeros((1, env.model.nv)))
    env.episode_length_buf[0] = env.max_episode_length - 1  # env 0 times out on this step
    _, _, done, ex = env.step(torch.zeros(2, desc.num_joints))
    assert done.tolist() == [1.0, 1.0]
    assert list(env.curriculum.levels) == [3, 1]
    assert float(ex["log"]["terrain/level"]) == 2.0  # logged before the resets of this step
    types = env.terrain.col_types
    assert types[0] != types[1]  # env 0 and env 1 stand on different terrain types
    assert float(ex["log"][f"terrain/level_{types[0]}"]) == 2.0  # and per terrain type of the envs' columns
    assert env.episode_progress.tolist() == [0.0, 0.0] and env.episode_commanded.tolist() == [0.0, 0.0]
    _, _, _, ex = env.step(torch.zeros(2, desc.num_joints))
    assert float(ex["log"][f"terrain/level_{types[0]}"]) == 3.0 and float(ex["log"][f"terrain/level_{types[1]}"]) == 1.0
    assert {k for k in ex["log"] if k.startswith("terrain/level_")} == {f"terrain/level_{t}" for t in types[:2]}


def test_env_measures_progress_along_the_commands():
    import torch

    from unilegs.training.env import LocomotionEnv

    desc = load_robot("go2")
    cfg = load_config("cpu", {"env": {"num_envs": 2, "nthread": 1}, "terrain": {"kind": "flat"}})
    env = LocomotionEnv(desc, cfg, seed=0)
    env.set_commands(np.arange(2), np.array([[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]]))
    qvel = np.zeros((2, env.model.nv))
    qvel[:, 0:2] = [0.3, 0.4]  # heading 0: body x = world x
    qpos = np.tile(env.home, (2, 1))
    qpos[:, :3] = env.qpos[:, :3]
    env.set_state(np.arange(2), qpos, qvel)
    env.step(torch.from_numpy(np.tile(env.init_action, (2, 1)).astype(np.float32)))
    vx = env.last_state["lin_vel"][0, 0]
    assert env.episode_progress[0] == pytest.approx(vx * env.dt) and env.episode_commanded[0] == pytest.approx(
        0.5 * env.dt
    )
    assert env.episode_progress[1] == 0.0 and env.episode_commanded[1] == 0.0  # no command: no progress counted


def test_fixed_difficulty_tiles_match_the_stated_sizes():
    leg = 0.426
    cfg = fixed_difficulty(tcfg(kind="stairs_up"), "medium", leg)
    grid = build_terrain(cfg, leg, np.random.default_rng(0))
    assert set(grid.col_types) == {"stairs_up"}
    steps = np.unique(np.round(np.diff(np.unique(np.round(grid.field.heights, 6))), 6))
    np.testing.assert_allclose(steps, [DIFFICULTY["medium"]["step_height_leg"] * leg], atol=1e-6)
    gaps = fixed_difficulty(tcfg(kind="gaps"), "medium", leg)
    tile = make_tile("gaps", 0.7, 80, gaps, leg, np.random.default_rng(0))
    assert _gap_opening(tile, gaps["tile_size"] / 80) == pytest.approx(0.30)


def _gap_opening(tile: np.ndarray, cell: float) -> float:
    """The width of the ditch at the ground along the tile's middle row, right of the centre: from the last vertex at
    ground height to the next vertex at ground height (the surface between two vertices is linear, so a foot falls in
    anywhere between)."""
    row = tile[tile.shape[0] // 2, tile.shape[1] // 2 :]
    sunk = np.flatnonzero(row < 0)
    return 0.0 if sunk.size == 0 else (sunk.size + 1) * cell


@pytest.mark.parametrize("width", [0.03, 0.05, 0.10, 0.15, 0.30, 0.45])
def test_gap_opening_at_the_ground_is_the_stated_width(width: float) -> None:
    """The smallest ditch (one sunken vertex) opens two cells, so a narrower crack is no ditch, not a notch twice its
    width that a foot wedges into."""
    cell, leg = 0.05, 0.4
    cfg = tcfg(kind="gaps") | {"gap_width": [width / leg] * 2}
    tile = make_tile("gaps", 0.5, 80, cfg, leg, np.random.default_rng(0))  # 4 m at 0.05 m
    expected = 0.0 if width < 1.5 * cell else width
    assert _gap_opening(tile, cell) == pytest.approx(expected, abs=cell / 2)


def test_gap_opening_on_the_built_ground() -> None:
    """The same width measured on the simulated ground itself: the length of a line out of the platform, sampled every
    millimetre, over which the built height field is below ground level."""
    leg = 0.426
    cfg = fixed_difficulty(tcfg(kind="gaps"), "medium", leg)
    grid = build_terrain(cfg, leg, np.random.default_rng(0))
    cx, cy = grid.centers[1, 2]
    x = cx + np.arange(0.0, cfg["tile_size"] / 2, 0.001)
    below = grid.height_at(x, np.full_like(x, cy)) < -1e-9
    assert below.sum() * 0.001 == pytest.approx(DIFFICULTY["medium"]["gap_width_m"], abs=0.002)
