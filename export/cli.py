"""``unilegs-export``: a trained student checkpoint -> one self-describing ONNX file per robot.

    unilegs-export student.pt                       # -> student_go2.onnx for the default robot (go2)
    unilegs-export student.pt -o policy.onnx --robot a1
    unilegs-export student.pt --recorded runs/distill/data/a1.npz --robot a1   # parity also on a collected dataset
    unilegs-export --wrap motion.pt --layout legged_gym_go2 --robot go2 -o go2.onnx   # another framework's policy

The checkpoint is what ``unilegs-train student`` writes: ``{"format": "unilegs-student", "student": kind, "hparams":
{...}, "state_dict": {...}, ...}``. The export bakes the robot's morphology descriptor into the graph, so the file takes
only the contract's ``obs`` and the runtime needs nothing else. Parity against torch is checked and printed, on random
observations and on recorded ones: by default the exported policy itself drives the robot in the simulator for
``--record-steps`` control steps (4 envs) and the observations it visits are the recorded set; ``--recorded F.npz``
uses a dataset written by ``unilegs-train collect`` instead.
"""

from __future__ import annotations

import pickle
import sys
from pathlib import Path

import numpy as np

from unilegs.checks import OneLineParser, output_file
from unilegs.contract import ContractError
from unilegs.robot import DescriptionError, load_robot
from unilegs.training.students import (
    CheckpointError,
    is_unsafe_pickle,
    load_error_line,
    load_student,
    unsafe_pickle_reason,
)

RECORD_ENVS = 4


def record_observations(desc, policy, steps: int, seed: int = 0) -> np.ndarray:
    """Observations the torch ``policy`` visits when it drives ``desc`` in the evaluation env for ``steps`` steps."""
    from unilegs.training.distill import numpy_act_fn, rollout_pairs
    from unilegs.training.evaluate import eval_config

    act = numpy_act_fn(policy)
    return rollout_pairs(
        desc, act, act, steps * RECORD_ENVS, RECORD_ENVS, seed, eval_config("flat"), action_noise=0.0
    ).obs


def load_recorded(path: str | Path, desc) -> np.ndarray:
    """The observations of a collected dataset (``RobotData`` .npz); they must fit ``desc``'s contract."""
    from unilegs.contract import ObservationLayout
    from unilegs.training.distill import RobotData

    try:
        obs = RobotData.load(path).obs
    except (OSError, KeyError, ValueError) as e:
        raise ContractError(f"{path}: not a dataset written by unilegs-train collect ({e})") from e
    size = ObservationLayout(desc.num_joints).size
    if obs.ndim != 2 or obs.shape[1] != size:
        raise ContractError(f"{path}: observations of shape {obs.shape}; robot {desc.name} takes (N, {size})")
    obs = obs[:200]  # parity runs every row at batch 1: 200 rows keep it to seconds
    if not np.isfinite(obs).all():  # else parity would fail later as a misleading "ONNX differs from torch"
        raise ContractError(f"{path}: the observations hold non-finite values")
    return obs


def export_student(
    checkpoint: str | Path, robot: str, output: str | Path | None = None, recorded_obs=None, record_steps: int = 50
):
    """Export one robot's policy from a student checkpoint; returns the ``ExportReport``.

    Parity is checked on ``recorded_obs`` when given, else on ``record_steps`` steps of the policy driving the robot
    (0: random observations only)."""
    from unilegs.export.onnx_io import export_policy
    from unilegs.training.students import MAX_JOINTS, RobotPolicy

    model, ckpt = load_student(checkpoint)
    desc = load_robot(robot)
    if desc.num_joints > MAX_JOINTS:
        raise ContractError(
            f"robot {desc.name} has {desc.num_joints} joints; the student describes at most {MAX_JOINTS}"
        )
    out = Path(output) if output else Path(checkpoint).with_name(f"{Path(checkpoint).stem}_{desc.name}.onnx")
    extra = {
        "student": ckpt["student"],
        "checkpoint": Path(checkpoint).name,
        "train_robots": ckpt.get("train_robots", []),
        "zero_shot": desc.name not in ckpt.get("train_robots", []),
    }
    policy = RobotPolicy(model, desc).eval()
    if recorded_obs is None and record_steps > 0:
        recorded_obs = record_observations(desc, policy, record_steps)
    return export_policy(policy, desc, out, extra, recorded_obs)


def export_teacher(checkpoint: str | Path, output: str | Path | None = None, record_steps: int = 50):
    """Export a teacher's actor (rsl_rl, normaliser included) for the robot it was trained on."""
    from unilegs.export.onnx_io import export_policy
    from unilegs.training.evaluate import load_teacher_actor

    path = Path(checkpoint)
    try:  # a missing file raises FileNotFoundError from load_teacher_actor, reported by main()
        desc, actor, cfg = load_teacher_actor(path)
    except pickle.UnpicklingError as e:  # torch.load(weights_only=True) refused an object, or not a pickle at all
        why = (
            f"refused: {unsafe_pickle_reason(e)}"
            if is_unsafe_pickle(e)
            else f"not a torch checkpoint ({load_error_line(e)})"
        )
        raise CheckpointError(f"{path}: {why}") from None
    except (KeyError, RuntimeError, TypeError, ValueError) as e:
        raise CheckpointError(f"{path}: not a teacher checkpoint with a config.toml beside it ({e})") from e
    out = Path(output) if output else path.with_name(f"teacher_{desc.name}.onnx")
    policy = actor.as_onnx(verbose=False).eval()
    recorded = record_observations(desc, policy, record_steps) if record_steps > 0 else None
    return export_policy(policy, desc, out, {"teacher": path.name, "preset": cfg.get("preset")}, recorded)


def check_output(output: str | None, inputs: tuple[str | None, ...] = ()) -> None:
    """``-o`` must name an ``.onnx`` file in a writable directory, and none of the ``inputs`` (``OSError`` /
    ``ValueError`` with one line otherwise): an export never replaces the checkpoint or policy it reads."""
    if output is not None:
        output_file("-o", output, ".onnx", inputs)


def main(argv: list[str] | None = None) -> int:
    ap = OneLineParser(prog="unilegs-export", description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoint", nargs="?", help="student checkpoint (.pt) written by unilegs-train student")
    ap.add_argument(
        "--wrap",
        metavar="POLICY",
        help="wrap another framework's policy (.onnx or TorchScript) under --layout (see export/wrap.py)",
    )
    ap.add_argument("--layout", help="with --wrap: a layout name (configs/layouts) or .toml path")
    ap.add_argument("-o", "--output", help="output .onnx path (default: <checkpoint>_<robot>.onnx)")
    ap.add_argument("--robot", default="go2", help="robot to export for (default: go2)")
    ap.add_argument("--teacher", action="store_true", help="the checkpoint is a teacher (exported for its own robot)")
    ap.add_argument(
        "--record-steps",
        type=int,
        default=50,
        help="parity on the observations of this many simulated steps of the policy (default 50; 0: off)",
    )
    ap.add_argument("--recorded", help="parity on the observations of this dataset (.npz from unilegs-train collect)")
    args = ap.parse_args(argv)
    if (args.wrap is None) == (args.checkpoint is None) or (args.wrap is None) != (args.layout is None):
        ap.error("give either a checkpoint, or --wrap POLICY with --layout L.toml")
    try:
        # before minutes of export and parity: a directory or an unwritable place for -o is a usage error
        check_output(args.output, (args.checkpoint, args.wrap, args.recorded))
        if not 0 <= args.record_steps <= 10_000:
            raise ContractError(f"--record-steps must be in [0, 10000], got {args.record_steps}")
        if args.wrap:
            from unilegs.export.wrap import wrap_policy

            report = wrap_policy(args.wrap, args.layout, args.robot, args.output)
        elif args.teacher:
            report = export_teacher(args.checkpoint, args.output, args.record_steps)
        else:
            recorded = load_recorded(args.recorded, load_robot(args.robot)) if args.recorded else None
            report = export_student(args.checkpoint, args.robot, args.output, recorded, args.record_steps)
    except (CheckpointError, DescriptionError, ContractError, OSError, ValueError) as e:  # FileNotFoundError: OSError
        print(f"unilegs-export: {e}", file=sys.stderr)
        return 2
    print(f"unilegs-export: {report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
