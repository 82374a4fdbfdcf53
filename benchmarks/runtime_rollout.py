"""Run an exported policy through the real runtime (sim HAL, lockstep) for a set of commands, and report.

    python benchmarks/runtime_rollout.py models/teachers/go2/teacher_go2.onnx [--robot go2] [--seconds 20]
    python benchmarks/runtime_rollout.py POLICY.onnx --from-spawn    # WALK starts like a training episode

This is the sim-to-sim check the env evaluation cannot give: the policy goes through the runtime's whole path
(PASSIVE -> STAND -> WALK, observation assembly, safety limits, watchdogs) exactly as `unilegs-run` runs it. Per
command it prints the distance walked, the mean velocity over the WALK phase, the first fault and the limit counts.
"""

from __future__ import annotations

import argparse

import numpy as np

from unilegs.hal.sim import SimHal
from unilegs.robot import load_robot
from unilegs.runtime.loop import ControlLoop, LoopConfig
from unilegs.runtime.operator import FixedCommand
from unilegs.runtime.policy import OnnxPolicy

COMMANDS = ((0.5, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 0.8), (0.0, 0.0, 0.0))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("policy")
    ap.add_argument("--robot", default="go2")
    ap.add_argument("--seconds", type=float, default=20.0, help="WALK duration per command")
    ap.add_argument("--from-spawn", action="store_true", help="skip PASSIVE and the 2 s stand (start like training)")
    args = ap.parse_args()
    desc = load_robot(args.robot)
    policy = OnnxPolicy.load(args.policy, desc)
    pre = (0.0, 0.02, 0.0) if args.from_spawn else (1.0, 2.0, 0.5)
    print(f"{args.policy} on {desc.name}, {'from spawn' if args.from_spawn else 'after PASSIVE + STAND'}")
    for cmd in COMMANDS:
        hal = SimHal(desc, realtime=False)
        hal.open()
        cfg = LoopConfig(duration_s=sum(pre) + args.seconds, passive_s=pre[0], stand_s=pre[1], walk_after_s=pre[2])
        loop = ControlLoop(hal, desc, policy, FixedCommand(cmd), hal.clock, cfg, log=lambda *_: None)
        x0 = hal.robot.data.qpos[:2].copy()
        loop.run()
        d = hal.robot.data.qpos[:2] - x0
        walk = [t for t, a, b in loop.stats.transitions if b == "WALK"]
        end = [t for t, a, b in loop.stats.transitions if a == "WALK"]
        walked = (end[0] if end else sum(pre) + args.seconds) - (walk[0] if walk else 0.0)
        fault = loop.fault or "none"
        print(f"  cmd {cmd}: walked {walked:5.1f} s, displacement ({d[0]:+.2f}, {d[1]:+.2f}) m, "
              f"mean vx {d[0] / max(walked, 1e-3):+.2f} m/s, fault {fault}, limits {dict(loop.safety.counts)}")
        hal.close()


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    main()
