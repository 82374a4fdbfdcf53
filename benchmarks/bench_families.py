"""Morphology families: what drawing a family costs, and env-steps/s with ``[family] enabled`` against off.

    python benchmarks/bench_families.py [--robot a1] [--envs 256] [--count 64] [--steps 100] [--reps 3]

Prints the seconds per variant drawn (draw + loader + compile + the short stand), the env construction time, and
env-only throughput (random actions, cpu preset, flat ground) with the family off and on, interleaved rep by rep so
both see the same load on a shared machine; the best rep of each is the figure (the least disturbed).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from unilegs.robot import load_robot
from unilegs.training import families
from unilegs.training.env import LocomotionEnv
from unilegs.training.presets import load_config


def steps_per_second(env: LocomotionEnv, steps: int, seed: int = 0) -> float:
    rng = np.random.default_rng(seed)
    actions = [torch.from_numpy(rng.normal(0, 0.5, (env.num_envs, env.num_actions)).astype(np.float32))]
    env.step(actions[0])  # warm up
    t = time.perf_counter()
    for _ in range(steps):
        env.step(actions[0])
    return steps * env.num_envs / (time.perf_counter() - t)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robot", default="a1")
    p.add_argument("--envs", type=int, default=256)
    p.add_argument("--count", type=int, default=64)
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--reps", type=int, default=3)
    args = p.parse_args()
    desc = load_robot(args.robot)
    over = {"env": {"num_envs": args.envs}, "terrain": {"kind": "flat"}}
    off_cfg = load_config("cpu", over)
    on_cfg = load_config("cpu", {**over, "family": {"enabled": True, "count": args.count}})
    fc = families.family_config(on_cfg["family"])
    t = time.perf_counter()
    vs = families.training_variants(desc, fc)
    drawn = len(vs) + fc.held_out_count
    print(
        f"{desc.name}: {drawn} variants ({fc.count} training + {fc.held_out_count} held out) drawn in "
        f"{time.perf_counter() - t:.1f} s ({(time.perf_counter() - t) / drawn * 1e3:.0f} ms each, "
        f"{sum(v.tries for v in vs) - len(vs)} redraws)"
    )
    t = time.perf_counter()
    off = LocomotionEnv(desc, off_cfg)
    t_off = time.perf_counter() - t
    t = time.perf_counter()
    on = LocomotionEnv(desc, on_cfg)  # the family is drawn already (cached): this is the env's own setup
    t_on = time.perf_counter() - t
    print(f"env setup: off {t_off:.2f} s, on {t_on:.2f} s ({len(on.morph.fields)} model fields per env)")
    rates: dict[str, list[float]] = {"off": [], "on": []}
    for _ in range(args.reps):
        rates["off"].append(steps_per_second(off, args.steps))
        rates["on"].append(steps_per_second(on, args.steps))
    for k, v in rates.items():
        print(f"family {k:3s}: {max(v):8.0f} env-steps/s best of {args.reps} ({', '.join(f'{x:.0f}' for x in v)})")


if __name__ == "__main__":
    main()
