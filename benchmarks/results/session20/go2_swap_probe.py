"""Which part of Go2's description costs the students speed at vx 1.0? Go2 with one group of fields taken from A1
(the closest training robot; the same leg and joint order), each student at the named command on flat ground,
8 episodes, seed 0: return and lin-vel error, against Go2 as is and A1 itself.
    python go2_swap_probe.py VX STUDENT.pt ...   -> one line per description and student"""

import dataclasses
import sys

from describe import map_joints

from unilegs.robot import load_robot
from unilegs.training.distill import student_act_fn
from unilegs.training.evaluate import evaluate_policy
from unilegs.training.students import load_student

TRUNK = ("trunk_size", "trunk_mass", "trunk_inertia", "trunk_com")
LEG = {
    "hip origins": ("origin",),
    "hip_to_thigh": ("hip_to_thigh",),
    "link lengths": ("thigh_length", "calf_length"),
    "leg masses": ("hip_mass", "thigh_mass", "calf_mass", "foot_mass"),
    "foot radius": ("foot_radius",),
}
JOINT = {
    "default pose": ("default",),
    "joint and action ranges": ("lower", "upper", "action_lower", "action_upper"),
    "joint dynamics": ("damping", "frictionloss", "armature"),
    "velocity limits": ("velocity_limit",),
}


def swap(go2, a1, robot=(), leg=(), joint=()):
    out = map_joints(go2, lambda i, k, j: {f: getattr(a1.legs[i].joints[k], f) for f in joint})
    legs = tuple(
        dataclasses.replace(lg, **{f: getattr(la, f) for f in leg}) for lg, la in zip(out.legs, a1.legs, strict=True)
    )
    return dataclasses.replace(out, legs=legs, **{f: getattr(a1, f) for f in robot})


vx, students = float(sys.argv[1]), [(s, load_student(s)[0]) for s in sys.argv[2:]]
go2, a1 = load_robot("go2"), load_robot("a1")
cases = {"go2 as is": go2, "a1 itself": a1, "go2, a1's trunk": swap(go2, a1, robot=TRUNK)}
cases |= {f"go2, a1's {k}": swap(go2, a1, leg=v) for k, v in LEG.items()}
cases |= {f"go2, a1's {k}": swap(go2, a1, joint=v) for k, v in JOINT.items()}
cases["go2, a1's base height"] = swap(go2, a1, robot=("base_height",))
for label, desc in cases.items():
    for path, model in students:
        r = evaluate_policy(desc, student_act_fn(model, desc), episodes=8, commands=((vx, 0.0, 0.0),), seed=0)
        print(
            f"{label:34s} {path:44s} return {r['return']:.1f} lin err {r['lin_vel_error']:.3f} "
            f"falls {r['fall_rate']:.2f}",
            flush=True,
        )
