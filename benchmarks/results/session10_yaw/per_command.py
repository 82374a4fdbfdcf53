"""Per-command returns behind one Table III row: the Go2 teacher and students on one Go2 model, flat, the table's
seeds and commands (training.evaluate.evaluate_policy, as unilegs-eval student runs it).

    python benchmarks/results/session10_yaw/per_command.py TEACHER.pt STUDENT.pt [STUDENT.pt ...] [--model menagerie]
"""

import argparse
from pathlib import Path

from unilegs.training.distill import student_act_fn
from unilegs.training.evaluate import evaluate_policy, load_robot_teacher
from unilegs.training.students import load_student

p = argparse.ArgumentParser()
p.add_argument("teacher")
p.add_argument("students", nargs="+")
p.add_argument("--model", default="builtin")
p.add_argument("--robot", default="go2")
args = p.parse_args()
desc, teacher, _ = load_robot_teacher(args.robot, args.teacher)
runs = {"teacher": evaluate_policy(desc, teacher, model=args.model)}
for s in args.students:
    runs[Path(s).stem] = evaluate_policy(desc, student_act_fn(load_student(s)[0], desc), model=args.model)
print(f"{args.robot} {args.model} flat, return (lin err / yaw err) per command; normalised by the teacher's return")
print(f"{'command':22s} " + " ".join(f"{k:>26s}" for k in runs))
for i, c in enumerate(runs["teacher"]["per_command"]):
    cells = []
    for r in runs.values():
        pc = r["per_command"][i]
        cells.append(f"{pc['return']:7.2f} ({pc['lin_vel_error']:.3f} / {pc['yaw_rate_error']:.3f})")
    print(f"{str(tuple(round(v, 2) for v in c['command'])):22s} " + " ".join(f"{x:>26s}" for x in cells))
t = runs["teacher"]["return"]
print(f"{'all':22s} " + " ".join(f"{r['return']:9.2f} = {r['return'] / t:.3f}".rjust(26) for r in runs.values()))
