"""``unilegs-robot``: bring your own robot.

    unilegs-robot import robot.xml [--pose 0.1,0.8,-1.5] [-o robot.toml]   # MJCF or URDF -> a description
    unilegs-robot check robot.toml [--model robot.xml]                      # what to look at before running it

``import`` derives the description (``unilegs.robot_import``; every derived number and every assumption is listed
in the file's header) and writes it only once it loads with ``unilegs.robot.load_robot``; any bad input is one line
on stderr, exit 2, nothing written. ``check`` prints per joint where the action range sits inside the runtime's
joint margin, and whether the robot holds its default pose at the stand gains and at the policy gains (builtin
model, and the file's own with ``--model``); exit 0 when nothing needs a look, 1 otherwise.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
from pathlib import Path

from unilegs.checks import OneLineParser
from unilegs.robot import JOINT_MARGIN, DescriptionError, RobotDescription, load_robot, target_bounds

EXIT_OK, EXIT_LOOK, EXIT_USAGE = 0, 1, 2


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog="unilegs-robot",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split("\n\n", 1)[1],
    )
    sub = p.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    i = sub.add_parser("import", help="derive a description (TOML) from an MJCF or URDF model")
    i.add_argument("model", help="MJCF (.xml, a robot or a scene) or URDF (.urdf) file")
    i.add_argument("-o", "--output", help="description to write (default: <name>.toml here)")
    i.add_argument(
        "--pose",
        help="default pose: ABDUCTION,THIGH,KNEE for every leg (abduction sign flipped on right "
        "legs) or 3 numbers per leg in the model's leg order (default: keyframe 'home')",
    )
    i.add_argument("--name", help="robot name (default: the model's)")
    i.add_argument("--torque-limit", type=float, help="N m, for joints whose actuators give none")
    i.add_argument(
        "--velocity-limit", type=float, default=30.0, help="rad/s, every joint (an MJCF has none; default 30)"
    )
    i.add_argument("--kp", type=float, default=20.0, help="policy PD stiffness (default 20, the paper's)")
    i.add_argument("--kd", type=float, default=0.5, help="policy PD damping (default 0.5)")
    i.add_argument("--stand-kp", type=float, default=60.0, help="stand-up stiffness (default 60, Go2's)")
    i.add_argument("--stand-kd", type=float, default=3.0, help="stand-up damping (default 3, Go2's)")
    i.add_argument("--force", action="store_true", help="overwrite the output file")
    c = sub.add_parser("check", help="print what to look at in a description")
    c.add_argument("robot", help="shipped robot name or .toml path")
    c.add_argument("--model", help="also stand the robot in this MJCF (its own model, as --model runs it)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return import_main(args) if args.command == "import" else check_main(args)
    except (DescriptionError, ValueError, OSError) as e:
        print(f"unilegs-robot: {e}", file=sys.stderr)
        return EXIT_USAGE


def _pose(text: str | None) -> list[float] | None:
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"--pose {text!r}: comma-separated numbers (radians) expected") from None
    if not all(abs(v) < 10 for v in values):
        raise ValueError(f"--pose {text!r}: angles in radians expected")
    return values


def import_main(args) -> int:
    import tomli_w

    from unilegs.checks import number
    from unilegs.robot_import import import_robot

    for flag, v, hi in (
        ("--velocity-limit", args.velocity_limit, 1000.0),
        ("--kp", args.kp, 10_000.0),
        ("--kd", args.kd, 1000.0),
        ("--stand-kp", args.stand_kp, 10_000.0),
        ("--stand-kd", args.stand_kd, 1000.0),
    ):
        number(flag, v, 0.0, hi, lo_open=True)
    if args.torque_limit is not None:
        number("--torque-limit", args.torque_limit, 0.0, 10_000.0, lo_open=True, unit="N m")
    pose = _pose(args.pose)
    if args.name is not None and not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", args.name):
        raise ValueError(f"--name {args.name!r}: a robot name is letters, digits, '_', '.' and '-' (no path)")
    if args.output is not None:  # an unwritable or existing output is refused before the model is read
        _check_output(Path(args.output), args.force)
    raw, desc, notes = import_robot(
        args.model,
        pose,
        args.name,
        args.torque_limit,
        args.velocity_limit,
        args.kp,
        args.kd,
        args.stand_kp,
        args.stand_kd,
        note=lambda s: print(f"unilegs-robot: note: {s}", file=sys.stderr),
    )
    out = Path(args.output or f"{desc.name}.toml")
    _check_output(out, args.force)
    header = [
        f"# {desc.name}: imported from {args.model} by unilegs-robot import.",
        "# Derived from the model: legs, joint axes and ranges, link lengths, masses, trunk inertia (diagonal "
        "in trunk axes), foot radius,",
        "# torque limits (actuator force ranges), default pose ("
        + ("--pose" if pose else "keyframe")
        + f"), base height (a 5 s stand on the model: {desc.base_height:.4f} m).",
        f"# Assumed (flags): velocity limit {args.velocity_limit} rad/s, policy kp {args.kp} / kd {args.kd}, "
        f"stand kp {args.stand_kp} / kd {args.stand_kd};",
        "# action ranges: the training quadrupeds' spans around the default pose, inside the runtime's joint margin.",
        *(f"# note: {n}" for n in notes),
        "",
    ]
    text = "\n".join(header) + tomli_w.dumps(raw)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.stem}.", suffix=".toml")
    try:  # written beside the target, checked by the loader, then renamed: never a half-written description
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it 0600; a description is an ordinary file
        load_robot(tmp)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    urdf = Path(args.model).suffix.lower() == ".urdf"  # --model runs MJCF files with a free joint, not a URDF
    print(
        f"unilegs-robot: wrote {out}: {desc.num_legs} legs, {desc.num_joints} joints, {desc.total_mass:.2f} kg, "
        f"base height {desc.base_height:.3f} m; next: unilegs-robot check {out}"
        + ("" if urdf else f" --model {args.model}")
    )
    return EXIT_OK


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _check_output(out: Path, force: bool) -> None:
    if out.suffix != ".toml":
        raise ValueError(f"-o {out}: a description is a .toml file")
    if out.exists() and not force:
        raise ValueError(f"-o {out}: exists (--force overwrites it)")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir() or not os.access(parent, os.W_OK):
        raise ValueError(f"-o {out}: folder {parent} does not exist or is not writable")


# ---- check -----------------------------------------------------------------------------------------------------------
def check_main(args) -> int:
    desc = load_robot(args.robot)
    model = None
    if args.model:
        from unilegs.mjcf import load_mjcf_model

        model = load_mjcf_model(args.model, desc)
    print(
        f"{desc.name}: {desc.num_legs} legs, {desc.num_joints} joints, {desc.total_mass:.2f} kg, base height "
        f"{desc.base_height:.3f} m, kp {desc.kp:g} / kd {desc.kd:g}, stand kp {desc.stand_kp:g} / "
        f"kd {desc.stand_kd:g}"
    )
    look = margins(desc)
    look += stands(desc, model, args.model)
    print("nothing to look at" if not look else f"{look} thing(s) to look at (LOOK above)")
    return EXIT_OK if not look else EXIT_LOOK


def margins(desc: RobotDescription) -> int:
    """Per joint: the action range against the target bounds (joint range minus ``JOINT_MARGIN``)."""
    lo, hi = target_bounds(desc.joint_lower, desc.joint_upper)
    a_lo, a_hi = desc.q_center - desc.q_range, desc.q_center + desc.q_range
    print(f"action ranges inside the runtime's joint margin ({JOINT_MARGIN} rad; targets beyond are clamped):")
    look = 0
    for k, j in enumerate(desc.joints):
        clear = (
            max(min(a_lo[k] - lo[k], hi[k] - a_hi[k]), 0.0)
            if min(a_lo[k] - lo[k], hi[k] - a_hi[k]) > -1e-9
            else min(a_lo[k] - lo[k], hi[k] - a_hi[k])
        )  # an end exactly at the bound is inside (float noise)
        inside = a_lo[k] <= j.default <= a_hi[k]
        flag = (
            ""
            if clear >= 0 and inside
            else "  LOOK: " + ("reaches the margin" if clear < 0 else "default pose outside the action range")
        )
        look += bool(flag)
        print(
            f"  {j.name:<24} range [{j.lower:+.3f}, {j.upper:+.3f}]  action [{a_lo[k]:+.3f}, {a_hi[k]:+.3f}]  "
            f"clear {clear:.3f}  default {j.default:+.3f}{flag}"
        )
    return look


def stands(desc: RobotDescription, model, model_path) -> int:
    """The default pose held at the stand gains and at the policy gains, 5 s each, on each model."""
    from unilegs.mjcf import build_model
    from unilegs.stand import stand

    models = [("builtin", build_model(desc), None)]
    if model is not None:
        models.append((Path(model_path).name, *model))
    print("stand in the default pose, 5 s of PD (trunk height over the last 2.5 s, largest tilt):")
    look = 0
    for label, m, joints in models:
        for gains, kp, kd in (("stand", desc.stand_kp, desc.stand_kd), ("policy", desc.kp, desc.kd)):
            r = stand(m, desc, joints, kp, kd)
            sag = r.lowest < 0.85 * desc.base_height
            flag = ""
            if not r.upright:
                flag = "  LOOK: fell over"
            elif gains == "stand" and (sag or r.highest > 1.15 * desc.base_height):
                flag = "  LOOK: not within 15 % of stand.base_height"
            elif gains == "policy" and sag:
                flag = "  (sinks at the policy gains: a policy must hold it up; the heavy training robots do too)"
            look += flag.startswith("  LOOK")
            print(
                f"  {label:<10} {gains:<6} kp {kp:g} kd {kd:g}: {r.lowest:.3f}-{r.highest:.3f} m "
                f"(base height {desc.base_height:.3f}), tilt {r.tilt_deg:.1f} deg{flag}"
            )
    return look


if __name__ == "__main__":
    sys.exit(main())
