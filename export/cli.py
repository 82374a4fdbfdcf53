"""``unilegs-export``: a trained student checkpoint -> one self-describing ONNX file per robot.

    unilegs-export student.pt                       # -> student_go2.onnx for the default robot (go2)
    unilegs-export student.pt -o policy.onnx --robot a1

The checkpoint is what ``unilegs-train student`` writes: ``{"format": "unilegs-student", "student": kind, "hparams":
{...}, "state_dict": {...}, ...}``. The export bakes the robot's morphology descriptor into the graph, so the file takes
only the contract's ``obs`` and the runtime needs nothing else. Parity against torch is checked and printed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from unilegs.contract import ContractError
from unilegs.robot import DescriptionError, load_robot
from unilegs.training.students import CheckpointError, load_student


def export_student(checkpoint: str | Path, robot: str, output: str | Path | None = None, recorded_obs=None):
    """Export one robot's policy from a student checkpoint; returns the ``ExportReport``."""
    from unilegs.export.onnx_io import export_policy
    from unilegs.training.students import MAX_JOINTS, RobotPolicy

    model, ckpt = load_student(checkpoint)
    desc = load_robot(robot)
    if desc.num_joints > MAX_JOINTS:
        raise ContractError(f"robot {desc.name} has {desc.num_joints} joints; the student describes at most "
                            f"{MAX_JOINTS}")
    out = Path(output) if output else Path(checkpoint).with_name(f"{Path(checkpoint).stem}_{desc.name}.onnx")
    extra = {"student": ckpt["student"], "checkpoint": Path(checkpoint).name,
             "train_robots": ckpt.get("train_robots", []), "zero_shot": desc.name not in ckpt.get("train_robots", [])}
    return export_policy(RobotPolicy(model, desc), desc, out, extra, recorded_obs)


def export_teacher(checkpoint: str | Path, output: str | Path | None = None):
    """Export a teacher's actor (rsl_rl, normaliser included) for the robot it was trained on."""
    from unilegs.export.onnx_io import export_policy
    from unilegs.training.evaluate import load_teacher_actor

    path = Path(checkpoint)
    try:  # a missing file raises FileNotFoundError from load_teacher_actor, reported by main()
        desc, actor, cfg = load_teacher_actor(path)
    except (KeyError, RuntimeError, TypeError) as e:
        raise CheckpointError(f"{path}: not a teacher checkpoint with a config.toml beside it ({e})") from e
    out = Path(output) if output else path.with_name(f"teacher_{desc.name}.onnx")
    return export_policy(actor.as_onnx(verbose=False), desc, out, {"teacher": path.name, "preset": cfg.get("preset")})


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="unilegs-export", description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoint", help="student checkpoint (.pt) written by unilegs-train student")
    ap.add_argument("-o", "--output", help="output .onnx path (default: <checkpoint>_<robot>.onnx)")
    ap.add_argument("--robot", default="go2", help="robot to export for (default: go2)")
    ap.add_argument("--teacher", action="store_true", help="the checkpoint is a teacher (exported for its own robot)")
    args = ap.parse_args(argv)
    try:
        if args.teacher:
            report = export_teacher(args.checkpoint, args.output)
        else:
            report = export_student(args.checkpoint, args.robot, args.output)
    except (CheckpointError, DescriptionError, ContractError, FileNotFoundError) as e:
        print(f"unilegs-export: {e}", file=sys.stderr)
        return 2
    print(f"unilegs-export: {report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
