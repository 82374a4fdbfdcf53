"""Session 12: a teacher on gap tiles of fixed widths (x its leg length): how often it falls crossing the ring ditch.

    python benchmarks/results/session12_saturation/gap_probe.py ROBOT CHECKPOINT [--depth M] WIDTH ...

The evaluation env (no randomisation) with every tile a `gaps` tile of WIDTH x leg (the training config's
`gap_width` pinned; `gap_depth` M, default the training's 1.0 m), 32 envs spawned on the platform
with a random heading, commanded vx 0.5 for 10 s (the ring is ~1 m from the spawn point, so every env meets it): the
share of envs that fell (terminated before the time-out) and the mean distance walked before the fall or the end.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from unilegs.training.evaluate import eval_config, fixed_command_env, load_teacher

ENVS, STEPS = 32, 500


def probe(desc, act, base: dict, width: float, depth: float) -> str:
    cfg = eval_config("gaps", base, leg_length=desc.leg_length)
    t = cfg["terrain"]
    t["gap_width"], t["gap_depth"] = [width, width], depth
    env = fixed_command_env(desc, cfg, np.tile([0.5, 0.0, 0.0], (ENVS, 1)), seed=1)
    obs = env.get_observations()["policy"].numpy()
    fell, dist = np.zeros(ENVS, dtype=bool), np.zeros(ENVS)
    start = env.qpos[:, :2].copy()
    with torch.inference_mode():
        for _ in range(STEPS):
            out, _, done, extras = env.step(torch.from_numpy(np.asarray(act(obs), dtype=np.float32)))
            walked = np.linalg.norm(env.last_state["base_pos"][:, :2] - start, axis=1)
            dist = np.where(fell, dist, walked)  # frozen at the fall (a reset moves the trunk back)
            fell |= done.numpy().astype(bool) & ~extras["time_outs"].numpy().astype(bool)
            obs = out["policy"].numpy()
    m = width * desc.leg_length
    return f"gap {width:.2f} x leg ({m:.3f} m), depth {depth} m: fell {fell.mean():.2f}, walked {dist.mean():.2f} m"


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("robot")
    p.add_argument("checkpoint")
    p.add_argument("widths", type=float, nargs="+", help="gap widths, x leg length")
    p.add_argument("--depth", type=float, default=1.0)
    args = p.parse_args()
    desc, act, base = load_teacher(args.checkpoint, args.robot)
    seconds = STEPS / desc.control_hz
    print(f"{args.checkpoint} on {args.robot} (leg {desc.leg_length:.3f} m), {ENVS} envs x {seconds:.0f} s")
    for w in args.widths:
        print(probe(desc, act, base, w, args.depth), flush=True)


if __name__ == "__main__":
    main()
