"""A second teacher for a robot's states at high joint damping (``--damped-teacher``): each env's label comes from
the teacher of its damping band, the rollouts run in the damped teacher's env, and bad input is one line, exit 2,
before any rollout, nothing written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

import unilegs.training.distill as distill_module
from unilegs.robot import load_robot
from unilegs.training.cli import train_main
from unilegs.training.distill import DampingSplitTeacher, load_labeller, rollout_pairs
from unilegs.training.env import LocomotionEnv
from unilegs.training.evaluate import eval_config

TEACHERS = Path(__file__).resolve().parents[2] / "models" / "teachers"
A1_FLAT, A1_AGILE = TEACHERS / "a1" / "model_799.pt", TEACHERS / "a1-agile" / "model_1216.pt"
A1_FAMILY, HEXAPOD = TEACHERS / "a1-family" / "model_3108.pt", TEACHERS / "hexapod" / "model_799.pt"


def constant(value: float, n: int):
    return lambda obs: np.full((len(obs), n), value, dtype=np.float32)


def test_split_picks_each_envs_teacher_by_its_damping():
    split = DampingSplitTeacher(constant(-0.5, 3), constant(0.5, 3), above=1.0)
    out = split(np.zeros((4, 7), dtype=np.float32), np.array([0.1, 1.0, 0.99, 2.5]))
    assert out[:, 0].tolist() == [-0.5, 0.5, -0.5, 0.5] and out.shape == (4, 3)
    assert (split(np.zeros((2, 7)), np.array([0.1, 0.2])) == -0.5).all()  # no damped env: the light teacher only


def test_rollout_labels_follow_the_damping_each_env_ran():
    """Over resets (0.1 s episodes, damping redrawn at each): a replica env stepped with the recorded actions has,
    at every step, the damping that chose each label."""
    desc = load_robot("a1")
    cfg = eval_config("flat")
    cfg["randomization"]["joint_damping"] = {"enabled": True, "range": [0.1, 2.5], "distribution": "uniform"}
    cfg["randomization"]["resample_on_reset"], cfg["env"]["episode_length_s"] = True, 0.1
    split = DampingSplitTeacher(constant(-0.05, desc.num_joints), constant(0.05, desc.num_joints), above=1.0)
    n, steps = 8, 12
    data = rollout_pairs(desc, split, split, pairs=n * steps, num_envs=n, seed=3, cfg=cfg, action_noise=0.0)
    replica = LocomotionEnv(desc, cfg, num_envs=n, seed=3)
    heavy = []
    for t in range(steps):
        heavy.append(replica.randomizer.damping.mean(axis=1) >= 1.0)
        replica.step(torch.from_numpy(data.actions[t * n : (t + 1) * n]))
    heavy = np.concatenate(heavy)
    assert np.array_equal(data.actions[:, 0] > 0, heavy)
    per_env = heavy.reshape(steps, n)
    assert (per_env != per_env[0]).any()  # some env changed band at a reset: labels followed the redraw


def test_load_labeller_runs_the_damped_teachers_env_and_refuses_what_cannot_split():
    desc, split, cfg = load_labeller(str(A1_FAMILY), (str(A1_AGILE), 1.0))
    assert isinstance(split, DampingSplitTeacher) and desc.name == "a1" and split.above == 1.0
    assert cfg["randomization"]["joint_damping"]["distribution"] == "uniform"  # a1-agile's, not a1-family's
    with pytest.raises(ValueError, match="trained for 'hexapod', not 'a1'"):
        load_labeller(str(A1_FAMILY), (str(HEXAPOD), 1.0))
    for above in (3.0, 2.5, 0.1):  # outside, or at an end of, its 0.1-2.5: one of the two would label nothing
        with pytest.raises(ValueError, match=f"on both sides of {above:g}"):
            load_labeller(str(A1_FAMILY), (str(A1_AGILE), above))
    with pytest.raises(ValueError, match="on both sides of 1"):  # DAgger's --dagger-set is laid over its env
        load_labeller(str(A1_FAMILY), (str(A1_AGILE), 1.0), {"randomization": {"joint_damping": {"range": [1.0, 2.5]}}})
    with pytest.raises(ValueError, match="joint damping on both sides"):
        load_labeller(str(A1_AGILE), (str(A1_FLAT), 1.0))  # a flat teacher's env draws no damping


def test_collect_with_a_damped_teacher_records_both(tmp_path, capsys, monkeypatch):
    seen = []
    monkeypatch.setattr(
        distill_module, "collect", lambda *a, **k: seen.append(k) or rollout_pairs(*_tiny(a[0], k["damped"]))
    )
    out = tmp_path / "pairs"
    argv = ["collect", "--teachers", str(tmp_path / "none"), "--teacher", f"a1={A1_FAMILY}", "--out", str(out)]
    assert train_main([*argv, "--damped-teacher", f"a1={A1_AGILE}", "--damped-above", "1.5"]) == 0
    assert seen[0]["damped"] == (str(A1_AGILE), 1.5) and (out / "a1.npz").is_file()
    assert f"and {A1_AGILE} at joint damping >= 1.5" in capsys.readouterr().out


def _tiny(ckpt, damped):
    desc, labeller, cfg = load_labeller(ckpt, damped)
    return desc, labeller, labeller, 8, 4, 0, distill_module.env_config_of(cfg)


@pytest.mark.parametrize(
    "extra, says",
    [
        (["--damped-teacher", f"a1={HEXAPOD}"], "trained for 'hexapod'"),
        (["--damped-teacher", "a1=nope/model_1.pt"], "teacher checkpoint not found"),
        (["--damped-teacher", f"go2={A1_AGILE}"], "--damped-teacher go2="),
        (["--damped-above", "1.5"], "give one"),
        (["--damped-teacher", f"a1={A1_AGILE}", "--damped-above", "nan"], "--damped-above"),
        (["--damped-teacher", f"a1={A1_AGILE}", "--damped-teacher", f"a1={A1_AGILE}"], "already has one"),
        (["--damped-teacher", f"hexapod={HEXAPOD}"], "hexapod has no teacher"),
    ],
)
def test_bad_damped_teachers_are_one_line_before_any_rollout(tmp_path, capsys, monkeypatch, extra, says):
    ran = []
    monkeypatch.setattr(distill_module, "collect", lambda *a, **k: ran.append(a))
    out = tmp_path / "pairs"
    argv = ["collect", "--teachers", str(tmp_path / "none"), "--teacher", f"a1={A1_FAMILY}", "--out", str(out)]
    assert train_main([*argv, *extra]) == 2
    lines = capsys.readouterr().err.strip().splitlines()  # a note on the robots without teachers, then the error
    assert says in lines[-1] and all(line.startswith("unilegs-train collect: ") for line in lines), lines
    assert not ran and not out.exists()


def test_student_refuses_a_damped_teacher_without_dagger(tmp_path, capsys):
    out = tmp_path / "s.pt"
    argv = ["student", "--kind", "mlp", "--data", str(tmp_path), "--damped-teacher", f"a1={A1_AGILE}"]
    assert train_main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "give --dagger" in err and len(err.strip().splitlines()) == 1 and not out.exists()


def test_student_refuses_a_dagger_set_that_leaves_one_band_empty(tmp_path, capsys):
    from tests.distill.test_distill_smoke import hold_teacher
    from unilegs.training.distill import DISTILL_PRESETS

    desc = load_robot("a1")
    teacher = hold_teacher(desc)
    p = DISTILL_PRESETS["tiny"]
    rollout_pairs(desc, teacher, teacher, p.pairs, p.collect_envs, 0, eval_config("flat")).save(tmp_path / "a1.npz")
    out = tmp_path / "s.pt"
    argv = ["student", "--kind", "mlp", "--data", str(tmp_path), "--preset", "tiny", "--dagger", "--out", str(out)]
    argv += ["--teachers", str(tmp_path / "none"), "--teacher", f"a1={A1_FAMILY}", "--damped-teacher", f"a1={A1_AGILE}"]
    assert train_main([*argv, "--dagger-set", "randomization.joint_damping.range=[1.0, 2.5]"]) == 2
    err = capsys.readouterr().err
    assert "on both sides of 1" in err and len(err.strip().splitlines()) == 1 and not out.exists(), err
