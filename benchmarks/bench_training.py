"""Training throughput: physics-only, env-only and end-to-end PPO env-steps/s, per robot.

    python benchmarks/bench_training.py [--robots go2 octopod] [--terrain flat] [--iterations 10] [--envs 256]
                                        [--repeats 3] [--epochs E --minibatches M] [--engine warp [--device cuda]]

* physics-only: the env's own ``mujoco.batch.Batch`` stepped ``decimation`` physics steps per env step with fixed
  controls (no PD, no observations, no rewards): the ceiling for this model and thread count;
* env-only: ``LocomotionEnv.step`` with random actions a ~ N(0, 0.5^2) (the spread of a fresh cpu-preset policy),
  PD every physics step, rewards, resets and observations included;
* end-to-end: rsl-rl-lib ``OnPolicyRunner.learn`` with the cpu preset (rollout + GAE + PPO update), env-steps per
  wall-clock second over whole iterations.

``--engine warp`` measures the same rows on MuJoCo Warp (``--device cuda``: simulation and PPO on the GPU).

All rates count policy-rate env steps (50 Hz); physics steps are 4x that. Each row is measured ``--repeats`` times,
interleaved (physics, env, PPO, physics, ...), and the medians are printed with ``e2e / physics``: the end-to-end
rate as a fraction of the physics-only rate of the same run, which moves less than either from run to run on a
shared VM.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import time

import numpy as np

# unilegs.training before torch: it sets torch's OpenMP wait policy and spin count, read when torch loads
from unilegs.robot import load_robot
from unilegs.training.env import LocomotionEnv
from unilegs.training.presets import load_config
from unilegs.training.train import make_runner

# isort: split
import machine  # benchmarks/machine.py, beside this script
import torch


def physics_rate(env: LocomotionEnv, steps: int = 100) -> float:
    env.batch.step(nstep=env.decimation)
    t = time.perf_counter()
    for _ in range(steps):
        env.batch.step(nstep=env.decimation)
    return steps * env.num_envs / (time.perf_counter() - t)


def env_rate(env: LocomotionEnv, steps: int = 200, seed: int = 0) -> float:
    rng = np.random.default_rng(seed)
    acts = [
        torch.from_numpy(rng.normal(0.0, 0.5, (env.num_envs, env.num_actions)).astype(np.float32)) for _ in range(steps)
    ]
    for a in acts[:10]:
        env.step(a)
    t = time.perf_counter()
    for a in acts:
        env.step(a)
    return steps * env.num_envs / (time.perf_counter() - t)


def ppo_rate(robot: str, cfg: dict, iterations: int) -> tuple[float, float, float]:
    """(env-steps/s, collection s/it, learning s/it) of the PPO loop, after one warm-up iteration."""
    desc = load_robot(robot)
    with contextlib.redirect_stdout(io.StringIO()):
        env, runner = make_runner(desc, cfg, log_dir=None)
        runner.learn(1)
    times: list[tuple[float, float]] = []
    orig = runner.logger.log

    def spy(**kw):  # with log_dir=None rsl_rl logs nothing; record the runner's own timings
        times.append((kw["collect_time"], kw["learn_time"]))
        return orig(**kw)

    runner.logger.log = spy
    t = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        runner.learn(iterations)
    wall = time.perf_counter() - t
    steps = iterations * cfg["runner"]["num_steps_per_env"] * env.num_envs
    c, lr = np.mean(times, axis=0)
    return steps / wall, float(c), float(lr)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--robots", nargs="+", default=["go2", "octopod"])
    p.add_argument("--terrain", default="flat", choices=("flat", "rough", "mixed"))
    p.add_argument("--iterations", type=int, default=10)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--envs", type=int, default=None)
    p.add_argument("--preset", default="cpu")
    p.add_argument("--epochs", type=int, default=None, help="PPO epochs (default: the preset's)")
    p.add_argument("--minibatches", type=int, default=None, help="PPO mini-batches (default: the preset's)")
    p.add_argument("--critic-frames", type=int, default=None, help="actor frames the critic sees (default: preset's)")
    p.add_argument("--engine", default="batch", choices=("batch", "warp"))
    p.add_argument("--device", default="cpu", choices=("cpu", "cuda"))
    args = p.parse_args()
    over: dict = {"terrain": {"kind": args.terrain}, "env": {"engine": args.engine, "device": args.device}}
    if args.envs:
        over["env"]["num_envs"] = args.envs
    if args.critic_frames is not None:
        over["env"]["critic_frames"] = args.critic_frames
    alg = {k: v for k, v in (("num_learning_epochs", args.epochs), ("num_mini_batches", args.minibatches)) if v}
    if alg:
        over["algorithm"] = alg
    cfg = load_config(args.preset, over)
    a = cfg["algorithm"]
    print(machine.describe())
    print(
        f"cores {os.cpu_count()}, torch threads {torch.get_num_threads()}, engine {args.engine} on {args.device}, "
        f"preset {args.preset}, "
        f"terrain {args.terrain}, envs {cfg['env']['num_envs']}, {cfg['actor']['hidden_dims']} nets, PPO "
        f"{a['num_learning_epochs']} epochs x {a['num_mini_batches']} mini-batches, critic sees "
        f"{cfg['env']['critic_frames'] or 'all'} actor frames, {args.iterations} iterations, "
        f"medians of {args.repeats}"
    )
    for robot in args.robots:
        rows: list[tuple[float, float, float, float, float]] = []
        for _ in range(args.repeats):
            env = LocomotionEnv(load_robot(robot), cfg, seed=0)
            pr = physics_rate(env)
            er = env_rate(env)
            del env
            e2e, ct, lt = ppo_rate(robot, cfg, args.iterations)
            rows.append((pr, er, e2e, ct, lt))
        pr, er, e2e, ct, lt = np.median(np.array(rows), axis=0)
        ratio = np.median([r[2] / r[0] for r in rows])
        print(
            f"{robot:8s} physics-only {pr:8.0f} env-steps/s ({4 * pr:7.0f} physics/s) | env-only {er:8.0f} "
            f"env-steps/s | end-to-end PPO {e2e:7.0f} env-steps/s (collect {ct:.2f} s + learn {lt:.2f} s "
            f"per iteration) | e2e / physics {ratio:.2f} (runs: "
            f"{', '.join(f'{r[2]:.0f}/{r[0]:.0f}' for r in rows)})",
            flush=True,
        )


if __name__ == "__main__":
    main()
