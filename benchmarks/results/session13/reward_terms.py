"""Session 13: where a student's return on a robot goes, reward term by term, against that robot's teacher.

    python benchmarks/results/session13/reward_terms.py go2 models/teachers/go2-robust/model_2308.pt \
        models/students/transformer_dagger.pt [--cmd 0.5,0,0] [--episodes 8]

Flat ground, the Table III evaluation's env (``evaluate.fixed_command_env``, level 4, seed 0, no randomisation); each
term is the sum over the episode of its per-step reward (scale x dt included), averaged over the episodes. The total
is their sum before the env's per-step clip at 0 (``only_positive``), so it can sit a little off the return.
"""

import argparse

import numpy as np
import torch

from unilegs.training.distill import student_act_fn
from unilegs.training.evaluate import eval_config, fixed_command_env, load_robot_teacher
from unilegs.training.students import load_student


def term_sums(desc, act, cmd, episodes):
    cfg = eval_config("flat", leg_length=desc.leg_length)
    cmds = np.repeat(np.asarray([cmd], dtype=np.float64), episodes, axis=0)
    env = fixed_command_env(desc, cfg, cmds, seed=0, model="builtin", level=4)
    obs = env.get_observations()["policy"].numpy()
    sums: dict[str, float] = {}
    with torch.inference_mode():
        for _ in range(env.max_episode_length):
            out, _, _, extras = env.step(torch.from_numpy(np.asarray(act(obs), dtype=np.float32)))
            for k, v in extras["log"].items():
                if k.startswith("reward/"):
                    sums[k[7:]] = sums.get(k[7:], 0.0) + float(v)
            obs = out["policy"].numpy()
    return sums


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("robot")
    p.add_argument("teacher")
    p.add_argument("student")
    p.add_argument("--cmd", action="append", default=None)
    p.add_argument("--episodes", type=int, default=8)
    a = p.parse_args()
    desc, teacher, _ = load_robot_teacher(a.robot, a.teacher)
    student = student_act_fn(load_student(a.student)[0], desc)
    for c in a.cmd or ["0.5,0,0", "1.0,0,0", "0,0.3,0"]:
        cmd = tuple(float(x) for x in c.split(","))
        t, s = term_sums(desc, teacher, cmd, a.episodes), term_sums(desc, student, cmd, a.episodes)
        print(f"cmd {cmd}: term, teacher, student, student - teacher (episode sums, mean of {a.episodes} episodes)")
        for k in t:
            print(f"  {k:20s} {t[k]:9.3f} {s[k]:9.3f} {s[k] - t[k]:+9.3f}")
        tt, st = sum(t.values()), sum(s.values())
        print(f"  {'total':20s} {tt:9.3f} {st:9.3f} {st - tt:+9.3f}")


if __name__ == "__main__":
    main()
