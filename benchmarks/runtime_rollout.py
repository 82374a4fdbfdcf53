"""Run an exported policy through the real runtime (sim HAL, lockstep) for a set of commands, and report.

    python benchmarks/runtime_rollout.py models/teachers/go2/teacher_go2.onnx [--robot go2] [--seconds 20]
    python benchmarks/runtime_rollout.py POLICY.onnx --from-spawn    # WALK starts like a training episode
    python benchmarks/runtime_rollout.py wrapped.onnx --cmd 0.5,0,0 --seconds 10 --model menagerie
    python benchmarks/runtime_rollout.py POLICY.onnx --robot imported.toml --model robot.xml --cmd 0,0.3,0
    python benchmarks/runtime_rollout.py POLICY.onnx --joint-damping 2     # what-if: the model's leg-joint damping

This is the sim-to-sim check the env evaluation cannot give: the policy goes through the runtime's whole path
(PASSIVE -> STAND -> WALK, observation assembly, safety limits, watchdogs) exactly as `unilegs-run` runs it. Per
command it prints the distance walked, the mean velocity over the WALK phase, the first fault and the limit counts.
"Heading frame" is the trunk's world velocity rotated by its yaw only, sampled every tick of WALK and averaged: the
speed along where the robot points, whatever it turned; the lowest trunk height in WALK tells a fall.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from unilegs.checks import number
from unilegs.hal.sim import SimHal, SimRobot
from unilegs.robot import load_robot
from unilegs.runtime.loop import ControlLoop, LoopConfig
from unilegs.runtime.operator import FixedCommand
from unilegs.runtime.policy import OnnxPolicy
from unilegs.runtime.safety import SafetyConfig

COMMANDS = ((0.5, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.3, 0.0), (0.0, 0.0, 0.8), (0.0, 0.0, 0.0))


class VelocityProbe:
    """A recorder stand-in: per tick, the mode, the trunk velocity in the heading frame and the trunk height."""

    def __init__(self, hal: SimHal) -> None:
        self.hal, self.samples = hal, []

    def tick(self, t: float, record: dict) -> None:
        d = self.hal.robot.data
        with self.hal._lock:  # real time: the physics thread steps this data
            qpos, qvel = d.qpos[:7].copy(), d.qvel[:6].copy()
        w, x, y, z = qpos[3:7]
        yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        c, s = np.cos(yaw), np.sin(yaw)
        vx, vy = qvel[0], qvel[1]
        self.samples.append((record["mode"], c * vx + s * vy, -s * vx + c * vy, qvel[5], float(qpos[2])))

    def event(self, t: float, kind: str, detail: str) -> None:
        pass

    def walk_means(self) -> tuple[float, float, float, float]:
        """Mean heading-frame vx, vy, yaw rate over WALK ticks, and the lowest trunk height there."""
        walk = np.array([s[1:] for s in self.samples if s[0] == "WALK"]).reshape(-1, 4)
        if not len(walk):
            return (float("nan"),) * 4
        return float(walk[:, 0].mean()), float(walk[:, 1].mean()), float(walk[:, 2].mean()), float(walk[:, 3].min())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("policy")
    ap.add_argument("--robot", default="go2")
    ap.add_argument("--seconds", type=float, default=20.0, help="WALK duration per command")
    ap.add_argument("--from-spawn", action="store_true", help="skip PASSIVE and the 2 s stand (start like training)")
    ap.add_argument(
        "--model", default="builtin", help="MuJoCo model of the robot: builtin, menagerie or the path of an MJCF file"
    )
    ap.add_argument("--cmd", action="append", help="vx,vy,wz (repeatable; default: four fixed commands)")
    ap.add_argument(
        "--joint-damping",
        type=float,
        default=None,
        metavar="D",
        help="set every leg joint's damping in the model to D N m s/rad (a what-if for one joint-dynamics term: "
        "the descriptions carry 0.1, Menagerie's Go2 2)",
    )
    ap.add_argument(
        "--realtime",
        action="store_true",
        help="physics in its own thread in real time, as unilegs-run runs it (default: lockstep, deterministic)",
    )
    args = ap.parse_args()
    try:  # a bad robot, policy or model file: one line, exit 2, before any run (the model is built once to check)
        desc = load_robot(args.robot)
        policy = OnnxPolicy.load(args.policy, desc)
        SimRobot(desc, args.model)
        if args.joint_damping is not None:
            number("--joint-damping", args.joint_damping, 0.0, 100.0, unit="N m s/rad")
    except ValueError as e:  # DescriptionError and ContractError are ValueErrors
        print(f"runtime_rollout: {e}", file=sys.stderr)
        sys.exit(2)
    pre = (0.0, 0.02, 0.0) if args.from_spawn else (1.0, 2.0, 0.5)
    what = "" if args.joint_damping is None else f", leg-joint damping set to {args.joint_damping:g}"
    print(
        f"{args.policy} on {desc.name}, model {args.model}{what}, "
        f"{'from spawn' if args.from_spawn else 'after PASSIVE + STAND'}"
    )
    commands = [tuple(float(v) for v in c.split(",")) for c in args.cmd] if args.cmd else COMMANDS
    for cmd in commands:
        hal = SimHal(desc, model=args.model, realtime=args.realtime)
        if args.joint_damping is not None:  # before open: the stand and the walk both run on the changed model
            hal.robot.model.dof_damping[hal.robot.vadr] = args.joint_damping
        hal.open()
        # in real time, unilegs-run's sim watchdogs (250 ms): the simulated robot stalls with this process
        safety = SafetyConfig(stale_state_s=0.25, overrun_s=0.25) if args.realtime else SafetyConfig()
        cfg = LoopConfig(
            duration_s=sum(pre) + args.seconds, passive_s=pre[0], stand_s=pre[1], walk_after_s=pre[2], safety=safety
        )
        probe = VelocityProbe(hal)
        loop = ControlLoop(hal, desc, policy, FixedCommand(cmd), hal.clock, cfg, recorder=probe, log=lambda *_: None)
        x0 = hal.robot.data.qpos[:2].copy()
        loop.run()
        d = hal.robot.data.qpos[:2] - x0
        walk = [t for t, a, b in loop.stats.transitions if b == "WALK"]
        end = [t for t, a, b in loop.stats.transitions if a == "WALK"]
        walked = (end[0] if end else sum(pre) + args.seconds) - (walk[0] if walk else 0.0)
        fault = loop.fault or "none"
        vx, vy, wz, low = probe.walk_means()
        print(
            f"  cmd {cmd}: walked {walked:5.1f} s, displacement ({d[0]:+.2f}, {d[1]:+.2f}) m, "
            f"mean vx {d[0] / max(walked, 1e-3):+.2f} m/s, heading frame vx {vx:+.3f} vy {vy:+.3f} m/s "
            f"wz {wz:+.3f} rad/s, lowest trunk {low:.3f} m, fault {fault}, limits {dict(loop.safety.counts)}"
        )
        hal.close()


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    main()
