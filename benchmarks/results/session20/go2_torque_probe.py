"""Is the students' Go2 vx 1.0 shortfall Go2's weaker hip and thigh motors (23.7 N m; A1 33.5, and training draws
motor strength x0.9-1.1 only)? Table III's Go2 row at the named commands (flat, 8 episodes each, seed 0), students
and the Go2 teacher, with Go2's torque limits as they are and each joint's limit raised to at least LIMIT.
    python go2_torque_probe.py LIMIT TEACHER.pt STUDENT.pt ...   -> one line per policy and torque model"""

import sys

from describe import map_joints

from unilegs.robot import load_robot
from unilegs.training.distill import student_act_fn
from unilegs.training.evaluate import evaluate_policy, load_teacher
from unilegs.training.students import load_student

COMMANDS = ((0.5, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.3, 0.0))


limit, teacher, students = float(sys.argv[1]), sys.argv[2], sys.argv[3:]
go2 = load_robot("go2")
raised = map_joints(go2, lambda i, k, j: {"torque_limit": max(j.torque_limit, limit)})
teacher_act = load_teacher(teacher, "go2")[1]  # observations in, actions out: the same on both descriptions
models = {s: load_student(s)[0] for s in students}
for name, desc in (("go2 as is", go2), (f"go2 torque >= {limit:g}", raised)):
    policies = {"teacher": teacher_act} | {s: student_act_fn(m, desc) for s, m in models.items()}
    for label, act in policies.items():
        r = evaluate_policy(desc, act, episodes=8, commands=COMMANDS, seed=0)
        cells = " ".join(
            f"{c['command']}: return {c['return']:.1f} err {c['lin_vel_error']:.3f}" for c in r["per_command"]
        )
        print(f"{name:22s} {label:45s} {cells}", flush=True)
