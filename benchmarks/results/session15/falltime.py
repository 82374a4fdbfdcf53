"""When a student falls: N envs of ROBOT hold one command for a 20 s flat episode (Table III's env, seed 0); prints
the falls and the second of each.   python falltime.py ROBOT STUDENT.pt [VX,VY,WZ] [--envs N]"""

import argparse

import numpy as np
import torch

from unilegs.robot import load_robot
from unilegs.training.distill import student_act_fn
from unilegs.training.evaluate import eval_config, fixed_command_env
from unilegs.training.students import load_student

p = argparse.ArgumentParser()
p.add_argument("robot")
p.add_argument("student")
p.add_argument("cmd", nargs="?", default="1.0,0,0")
p.add_argument("--envs", type=int, default=16)
args = p.parse_args()
cmd = tuple(map(float, args.cmd.split(",")))
desc = load_robot(args.robot)
act = student_act_fn(load_student(args.student)[0], desc)
cfg = eval_config("flat", None, 4, "medium", 0.0, "nominal", desc.leg_length, "training")
env = fixed_command_env(desc, cfg, np.repeat(np.array([cmd]), args.envs, axis=0), seed=0)
obs = env.get_observations()["policy"].numpy()
alive, fell_at = np.ones(args.envs, bool), np.full(args.envs, np.nan)
with torch.inference_mode():
    for k in range(env.max_episode_length):
        out, _, done, extras = env.step(torch.from_numpy(np.asarray(act(obs), np.float32)))
        ended = (done.numpy() > 0) & alive
        fell_at[ended & ~(extras["time_outs"].numpy() > 0)] = k * env.dt
        alive &= ~ended
        obs = out["policy"].numpy()
        if not alive.any():
            break
falls = fell_at[np.isfinite(fell_at)]
print(f"{args.robot} {args.student} cmd {cmd}: falls {len(falls)} of {args.envs}, at s {np.round(falls, 2).tolist()}")
