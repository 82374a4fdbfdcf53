"""The evaluation: repeated episodes of one command differ, and the same seed reproduces them exactly."""

from __future__ import annotations

import numpy as np

from unilegs.contract import initial_action
from unilegs.robot import load_robot
from unilegs.training.evaluate import evaluate_policy


def test_episodes_differ_and_the_seed_reproduces_them():
    desc = load_robot("a1")
    a0 = initial_action(desc).astype(np.float32)

    def hold(obs):  # a constant stand action: what differs between episodes is only where they start
        return np.tile(a0, (len(obs), 1))

    same_twice = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    first = evaluate_policy(desc, hold, episodes=1, commands=same_twice, seed=3)
    again = evaluate_policy(desc, hold, episodes=1, commands=same_twice, seed=3)
    other = evaluate_policy(desc, hold, episodes=1, commands=same_twice, seed=4)
    r = [c["return"] for c in first["per_command"]]
    assert r[0] != r[1]  # two episodes of one command start from different states
    assert [c["return"] for c in again["per_command"]] == r  # same seed, same states, same numbers
    assert [c["return"] for c in other["per_command"]] != r


def test_terrain_evaluation_is_seeded_and_harder_than_flat():
    """Per-terrain evaluation at a fixed difficulty: reproducible by seed; a standing robot on medium stairs and on
    flat ground scores differently (the terrain is really there)."""
    desc = load_robot("go2")
    a0 = initial_action(desc).astype(np.float32)

    def hold(obs):
        return np.tile(a0, (len(obs), 1))

    cmds = ((0.0, 0.0, 0.0),)
    first = evaluate_policy(desc, hold, terrain="stairs_down", difficulty="hard", episodes=2, commands=cmds, seed=1)
    again = evaluate_policy(desc, hold, terrain="stairs_down", difficulty="hard", episodes=2, commands=cmds, seed=1)
    flat = evaluate_policy(desc, hold, terrain="flat", episodes=2, commands=cmds, seed=1)
    assert first["return"] == again["return"] and first["fall_rate"] == again["fall_rate"]
    assert first["return"] != flat["return"]


def test_paper_reward_scores_table_two_alone():
    """``reward="paper"``: the CPU-scale shaping extras weigh 0 and Table II's terms keep their training weights; a
    walking teacher, paid by swing_height in training, scores less under the paper's reward on the same episodes."""
    import pytest

    from unilegs.training.evaluate import eval_config, load_robot_teacher
    from unilegs.training.rewards import PAPER_TERMS

    train, paper = (eval_config(reward=r)["rewards"]["scales"] for r in ("training", "paper"))
    assert set(train) == set(paper) and {k for k, v in paper.items() if v != 0} <= set(PAPER_TERMS)
    assert all(paper[k] == train[k] for k in PAPER_TERMS if k in train) and train["swing_height"] > 0
    desc, act, _ = load_robot_teacher("go2", "models/teachers/go2-robust/model_2308.pt")
    walk = ((0.5, 0.0, 0.0),)
    scored = {r: evaluate_policy(desc, act, episodes=1, commands=walk, reward=r) for r in ("training", "paper")}
    assert scored["paper"]["lin_vel_error"] == scored["training"]["lin_vel_error"]  # the same episode
    assert scored["paper"]["return"] < scored["training"]["return"] - 5.0
    with pytest.raises(ValueError, match="unknown reward 'style'"):
        eval_config(reward="style")
