"""A teacher's flat tracking per command at several leg-joint dampings (the description's damping replaced on every
joint; the description's armature and frictionloss kept, no latency or randomisation), 8 episodes a command,
seed 0.
    python damping_probe.py ROBOT D1,D2,... CHECKPOINT ...   -> one line per checkpoint and damping"""

import sys

from describe import map_joints

from unilegs.robot import load_robot
from unilegs.training.evaluate import evaluate_policy, load_teacher

COMMANDS = ((0.5, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.3, 0.0), (0.0, 0.0, 0.8))


robot, dampings, checkpoints = sys.argv[1], [float(x) for x in sys.argv[2].split(",")], sys.argv[3:]
for ckpt in checkpoints:
    act = load_teacher(ckpt, robot)[1]
    for d in dampings:
        r = evaluate_policy(
            map_joints(load_robot(robot), lambda i, k, j, d=d: {"damping": d}),
            act,
            episodes=8,
            commands=COMMANDS,
            seed=0,
        )
        cells = "  ".join(f"{c['command'][:3]} {c['tracking']:.3f}" for c in r["per_command"])
        print(
            f"{ckpt:48s} damping {d:4.2f}  tracking {r['tracking']:.3f} falls {r['fall_rate']:.3f}  {cells}", flush=True
        )
