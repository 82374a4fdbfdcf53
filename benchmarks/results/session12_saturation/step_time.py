"""Session 12: one mj_step of ROBOT's env model on one thread, MuJoCo's own timers, and solver / collision options.

    python benchmarks/results/session12_saturation/step_time.py go2

The state: an 8-env cpu-preset env on flat ground after 30 steps of random actions; each timing is the best of 3 x
2,000 steps, restarting from that state every 100 steps.
"""

import copy
import sys
import time

import mujoco
import numpy as np
import torch

from unilegs.robot import load_robot
from unilegs.training.env import LocomotionEnv
from unilegs.training.presets import load_config

D = mujoco.mjtDisableBit
OPTIONS = {
    "no island": lambda o: setattr(o, "disableflags", o.disableflags | D.mjDSBL_ISLAND),
    "no midphase": lambda o: setattr(o, "disableflags", o.disableflags | D.mjDSBL_MIDPHASE),
    "no nativeccd": lambda o: setattr(o, "disableflags", o.disableflags | D.mjDSBL_NATIVECCD),
    "no filterparent": lambda o: setattr(o, "disableflags", o.disableflags | D.mjDSBL_FILTERPARENT),
    "no sensor": lambda o: setattr(o, "disableflags", o.disableflags | D.mjDSBL_SENSOR),
    "dense jac": lambda o: setattr(o, "jacobian", 0),
    "sparse jac": lambda o: setattr(o, "jacobian", 1),
    "elliptic": lambda o: setattr(o, "cone", 1),
    "CG": lambda o: setattr(o, "solver", 1),
    "PGS": lambda o: setattr(o, "solver", 0),
    "iters 4": lambda o: setattr(o, "iterations", 4),
    "implicitfast": lambda o: setattr(o, "integrator", 3),
}


def step_us(m: mujoco.MjModel, q0: np.ndarray, v0: np.ndarray, ctrl: np.ndarray) -> float:
    d = mujoco.MjData(m)
    best = 1e9
    for _ in range(3):
        t = time.perf_counter()
        for i in range(2000):
            if i % 100 == 0:
                d.qpos[:], d.qvel[:], d.ctrl[:] = q0, v0, ctrl
            mujoco.mj_step(m, d)
        best = min(best, (time.perf_counter() - t) / 2000)
    return best * 1e6


def main() -> None:
    cfg = load_config("cpu", {"terrain": {"kind": "flat"}, "env": {"num_envs": 8}})
    env = LocomotionEnv(load_robot(sys.argv[1]), cfg, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(30):
        env.step(torch.from_numpy(rng.normal(0, 0.5, (8, env.num_actions)).astype(np.float32)))
    m, d = env.batch.get_model(0), env.batch.get_data(0)
    o = m.opt
    print(
        f"nv {m.nv}, ngeom {m.ngeom}, integrator {o.integrator}, cone {o.cone}, solver {o.solver}, "
        f"iterations {o.iterations}, jacobian {o.jacobian}"
    )
    q0, v0, ctrl = d.qpos.copy(), d.qvel.copy(), d.ctrl.copy()
    timed = mujoco.MjData(m)
    timed.qpos[:], timed.qvel[:], timed.ctrl[:] = q0, v0, ctrl
    for _ in range(2000):
        mujoco.mj_step(m, timed)
    for i, name in enumerate(list(mujoco.mjtTimer.__members__)[: len(timed.timer)]):
        if timed.timer[i].number:
            print(f"  {name:24s} {timed.timer[i].duration / timed.timer[i].number * 1e6:6.2f} us")
    print(f"base {step_us(m, q0, v0, ctrl):.1f} us per mj_step")
    for name, change in OPTIONS.items():
        mm = copy.copy(m)
        change(mm.opt)
        print(f"{name:16s} {step_us(mm, q0, v0, ctrl):.1f} us")


if __name__ == "__main__":
    main()
