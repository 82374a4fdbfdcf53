"""Session 12: what the env's physics calls cost per policy step (ROBOT, flat, cpu preset, 256 envs), from one state.

    python benchmarks/results/session12_saturation/physics_calls.py [ROBOT]

4 x step(), the same with bound reads between, step(nstep=4), and rollout(4) with a control schedule, on the env's
batch and on a persistent copy; every call restarts from the same walking state (40 steps of random actions).
"""

import sys
import time

import numpy as np
import torch
from mujoco import batch as mb

from unilegs.robot import load_robot
from unilegs.training.env import LocomotionEnv
from unilegs.training.presets import load_config


def main() -> None:
    robot = sys.argv[1] if len(sys.argv) > 1 else "go2"
    env = LocomotionEnv(load_robot(robot), load_config("cpu", {"terrain": {"kind": "flat"}}), seed=0)
    rng = np.random.default_rng(0)
    for _ in range(40):
        env.step(torch.from_numpy(rng.normal(0, 0.5, (env.num_envs, env.num_actions)).astype(np.float32)))
    b = env.batch
    q0, v0, c0 = b.bind("qpos").copy(), b.bind("qvel").copy(), b.bind("ctrl").copy()
    persistent = mb.Batch(b.model, b.nsim, nthread=b.nthread, persistent=True)
    for name in mb.MODEL_FIELDS:
        if (e := b.expanded(name)) is not None:
            persistent.expand(name)[...] = e
    ctrl4 = np.repeat(c0[:, None, :], 4, axis=1)

    def ms(call, x, n: int = 60) -> float:
        total = 0.0
        for _ in range(n):
            x.bind("qpos")[...], x.bind("qvel")[...], x.bind("ctrl")[...] = q0, v0, c0
            t = time.perf_counter()
            call(x)
            total += time.perf_counter() - t
        return total / n * 1e3

    def with_reads(x) -> None:
        for _ in range(4):
            x.step()
            x.bind("qpos")[:, 7:].copy(), x.bind("sensordata").copy()

    calls = {
        "4 x step()": lambda x: [x.step() for _ in range(4)],
        "4 x step() + bind reads": with_reads,
        "step(nstep=4)": lambda x: x.step(nstep=4),
        "rollout(4, ctrl, sensordata)": lambda x: x.rollout(4, control=ctrl4, record=("sensordata",)),
    }
    print(f"{robot}: nthread {b.nthread}, nsim {b.nsim}")
    for _ in range(2):
        for kind, x in (("shared", b), ("persistent", persistent)):
            for name, call in calls.items():
                print(f"  {kind:10s} {name:30s} {ms(call, x):6.2f} ms per policy step")


if __name__ == "__main__":
    main()
