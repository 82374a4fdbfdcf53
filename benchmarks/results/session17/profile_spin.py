"""Where one PPO iteration's time goes at each OpenMP spin count (go2, cpu preset, flat, 256 envs).

    python benchmarks/results/session17/profile_spin.py [--spins 0 100 300 1000 3000 10000 300000] [--iterations 20]

Each spin count runs in its own process (libgomp reads ``GOMP_SPINCOUNT`` once, when torch loads). In it: rsl_rl's
loop for ``--iterations`` iterations after two warm-up ones, with in-process timers around ``alg.act``,
``env.step``, ``Batch.step``, rsl_rl's ``check_nan``, ``alg.process_env_step`` and ``alg.update``; then the fused
Adam step over the teacher's actor and critic parameters (100 steps, random gradients). Milliseconds per iteration
(6,144 env steps), except Adam (microseconds per step).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys


def child(iterations: int) -> None:
    import contextlib
    import io
    import time
    from collections import defaultdict

    from unilegs.robot import load_robot
    from unilegs.training.presets import load_config
    from unilegs.training.train import make_runner

    # isort: split
    import rsl_rl.runners.on_policy_runner as opr
    import torch

    cfg = load_config("cpu", {"terrain": {"kind": "flat"}})
    with contextlib.redirect_stdout(io.StringIO()):
        env, runner = make_runner(load_robot("go2"), cfg, log_dir=None)
        runner.learn(2)
    acc: dict[str, float] = defaultdict(float)

    def timed(fn, key):
        def call(*a, **k):
            t = time.perf_counter()
            out = fn(*a, **k)
            acc[key] += time.perf_counter() - t
            return out

        return call

    alg = runner.alg
    alg.act, env.step = timed(alg.act, "act"), timed(env.step, "env.step")
    env.batch.step = timed(env.batch.step, "Batch.step")
    alg.process_env_step, alg.update = timed(alg.process_env_step, "process"), timed(alg.update, "update")
    opr.check_nan = timed(opr.check_nan, "check_nan")
    t = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        runner.learn(iterations)
    wall = (time.perf_counter() - t) / iterations
    params = [p for m in (alg.actor, alg.critic) for p in m.parameters()]
    for p in params:
        p.grad = torch.randn_like(p)
    adam = torch.optim.Adam(params, lr=1e-4, fused=True)
    for _ in range(5):
        adam.step()
    t0 = time.perf_counter()
    for _ in range(100):
        adam.step()
    adam_us = (time.perf_counter() - t0) / 100 * 1e6
    ms = {k: 1e3 * v / iterations for k, v in acc.items()}
    print(
        f"spin {os.environ['GOMP_SPINCOUNT']:>7s} | iteration {1e3 * wall:6.1f} ms | act {ms['act']:5.1f} | "
        f"env.step {ms['env.step']:6.1f} (Batch.step {ms['Batch.step']:6.1f}) | check_nan {ms['check_nan']:4.1f} | "
        f"process {ms['process']:4.1f} | update {ms['update']:6.1f} | fused Adam step {adam_us:5.0f} us",
        flush=True,
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--spins", nargs="+", default=["0", "100", "300", "1000", "3000", "10000", "300000"])
    p.add_argument("--iterations", type=int, default=20)
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.child:
        child(a.iterations)
        return
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
    import machine  # benchmarks/machine.py

    print(machine.describe(), flush=True)
    for spin in a.spins:
        env = os.environ | {"OMP_WAIT_POLICY": "PASSIVE", "GOMP_SPINCOUNT": spin}
        subprocess.run([sys.executable, __file__, "--child", "--iterations", str(a.iterations)], env=env, check=True)


if __name__ == "__main__":
    main()
