"""Command lines of the second stage: ``unilegs-train collect|student`` and ``unilegs-eval student``.

    unilegs-train collect [--teachers models/teachers] [--preset cpu|paper] [--out runs/distill/data]
                          [--engine batch|warp] [--device cpu|cuda]
    unilegs-train student --kind transformer|mlp [--data runs/distill/data] [--preset cpu] [--dagger] [--out F.pt]
                          [--device cpu|cuda] [--engine batch|warp]     # cuda: the student trains on the GPU
    unilegs-train student --kind transformer --init runs/distill/transformer.pt --dagger   # DAgger on a student
    unilegs-train student --kind mlp --init runs/distill/mlp.pt --dagger --dagger-rounds 2   # rounds: preset's
    unilegs-train student --kind mlp --init runs/distill/mlp.pt --dagger --dagger-epochs 10  # retraining per round
    unilegs-eval student --students runs/distill/transformer.pt runs/distill/mlp.pt [--teachers models/teachers]
                         [--episodes 8] [--seed S] [--out runs/distill/table3]
                         [--terrain flat|mixed|TILE] [--difficulty easy|medium|hard] [--reward training|paper]
                         [--held-out [ROBOT ...]] [--model [ROBOT=]menagerie|MODEL.xml ...]

Teachers are found as the newest ``model_*.pt`` in ``<teachers>/<robot>`` or ``<teachers>/<robot>-cpu`` (default
``models/teachers``, where ``unilegs-train pack`` puts them), or given as ``--teacher robot=path``.

Table III's rows: the training robots and Go2 (the zero-shot test robot) on their builtin models, always;
``--held-out`` adds the held-out variants of training robots' families (the ``[family]`` of each robot's teacher:
``families.held_out_variants``), ``--model`` a robot (Go2 by default) on a model file. Every row is normalised by
the teacher of its robot evaluated on the same description (the variant) and model, with the same seeds, commands,
initial states and terrain as the students (``evaluate.evaluate_policy``).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from unilegs.checks import number, output_file
from unilegs.training.distill import (
    DISTILL_PRESETS,
    TEST_ROBOT,
    TRAIN_ROBOTS,
    RobotData,
    dagger,
    distill,
    format_table,
    normalized_rewards,
    save_student,
)
from unilegs.training.students import CheckpointError, load_student
from unilegs.training.terrain import DIFFICULTY, TERRAIN_KINDS


def add_parsers(sub) -> None:
    c = sub.add_parser("collect", help="roll out every training teacher and store (obs, teacher action) pairs")
    _teacher_args(c)
    _damped_args(c)
    _calibrate_arg(c)
    c.add_argument("--preset", choices=sorted(DISTILL_PRESETS), default="cpu")
    c.add_argument("--out", default="runs/distill/data")
    c.add_argument("--seed", type=int, default=0)
    _sim_args(c, "the rollouts' simulator (default: each teacher's, batch)", "the rollouts' device (warp)")
    s = sub.add_parser("student", help="distil the collected pairs into one student")
    s.add_argument("--kind", choices=("transformer", "mlp"), required=True)
    s.add_argument("--data", default="runs/distill/data")
    s.add_argument("--preset", choices=sorted(DISTILL_PRESETS), default="cpu")
    s.add_argument("--epochs", type=int, help="default: the preset's")
    s.add_argument(
        "--lr",
        type=float,
        help="peak learning rate of offline training (cosine to 5 %% of it); DAgger retraining uses half "
        "(default: the preset's)",
    )
    s.add_argument("--dagger", action="store_true", help="refine with DAgger rounds (needs --teachers)")
    s.add_argument("--dagger-rounds", type=int, help="default: the preset's")
    s.add_argument(
        "--dagger-epochs",
        type=int,
        help="epochs of retraining per DAgger round (default: a quarter of --epochs, at least 2)",
    )
    s.add_argument(
        "--dagger-envs",
        type=int,
        help="parallel envs of each DAgger rollout (default: the preset's "
        "collect_envs); more envs = shorter rollouts = more starts",
    )
    s.add_argument(
        "--init",
        help="start from this student checkpoint; with --dagger, refine it by DAgger only (no new offline training)",
    )
    s.add_argument(
        "--dagger-set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override one value of every DAgger rollout's env (each teacher's own config otherwise; repeatable), "
        "e.g. --dagger-set randomization.joint_damping.range=[1.0,2.5] for states at high joint damping",
    )
    _teacher_args(s)
    _damped_args(s)
    _calibrate_arg(s)
    s.add_argument("--out", help="checkpoint path (default runs/distill/<kind>.pt)")
    s.add_argument("--seed", type=int, default=0)
    _sim_args(
        s,
        "the DAgger rollouts' simulator (default: each teacher's)",
        "where the student trains (and, with --engine warp, where the DAgger rollouts run)",
    )


def _sim_args(p, engine_help: str, device_help: str) -> None:
    from unilegs.training.sim import DEVICES, ENGINES

    p.add_argument("--engine", choices=ENGINES, default=None, help=engine_help)
    p.add_argument("--device", choices=DEVICES, default="cpu", help=device_help)


def _check_devices(cmd: str, engine: str | None, sim_device: str, train_device: str | None = None) -> str | None:
    """One line (for exit code 2) when this installation cannot run the choice, else None; nothing is written yet."""
    import torch

    from unilegs.training.sim import EngineError, check_engine

    try:
        check_engine(engine or "batch", sim_device)
    except EngineError as e:
        return f"unilegs-train {cmd}: {e}"
    if train_device == "cuda" and not torch.cuda.is_available():
        return f"unilegs-train {cmd}: --device cuda: this torch ({torch.__version__}) sees no CUDA device"
    return None


def _teacher_args(p) -> None:
    p.add_argument(
        "--teachers",
        default="models/teachers",
        help="folder with <robot>/ or <robot>-cpu/ holding model_*.pt (default models/teachers)",
    )
    p.add_argument("--teacher", action="append", default=[], help="robot=checkpoint, overrides --teachers")


def _damped_args(p) -> None:
    p.add_argument(
        "--damped-teacher",
        action="append",
        default=[],
        metavar="ROBOT=CHECKPOINT",
        help="a second teacher of ROBOT: it labels the rollout states whose leg-joint damping is >= --damped-above, "
        "the robot's teacher the rest; the rollouts run in its training env, which must draw damping on both sides",
    )
    p.add_argument(
        "--damped-above", type=float, metavar="D", help="N m s/rad, the split of every --damped-teacher (default 1.0)"
    )


def _calibrate_arg(p) -> None:
    p.add_argument(
        "--calibrate-commands",
        action="append",
        default=[],
        metavar="[ROBOT=]REFERENCE",
        help="label each env with the teacher's action for its command scaled by a gain measured at the env's "
        "leg-joint damping (training/calibration.py); REFERENCE 'nominal': what the teacher does at the nominal "
        "damping (labels there unchanged), 'command': the commanded velocity itself (the teacher must follow every "
        "axis); bare: every teacher, ROBOT=: that robot's (repeatable, overrides a bare one)",
    )


def named_robots(items: list[str]) -> set[str]:
    """The robots ``--calibrate-commands`` names as ROBOT=REFERENCE."""
    return {i.rpartition("=")[0] for i in items if "=" in i}


def calibrations(items: list[str]) -> dict[str, str]:
    """``--calibrate-commands`` items as {robot: reference} (every training robot for a bare reference, a robot's
    own item over it); a one-line ``ValueError`` for an unknown robot or reference or a robot given twice."""
    from unilegs.training.calibration import REFERENCES

    parsed = [(item, *item.rpartition("=")) for item in items]  # (item, robot, "=", reference)
    for item, _, _, ref in parsed:
        if ref not in REFERENCES:
            raise ValueError(f"--calibrate-commands {item}: the reference is one of {', '.join(REFERENCES)}")
    bare = [ref for _, _, sep, ref in parsed if not sep]
    if len(bare) > 1:
        raise ValueError("--calibrate-commands: give one bare REFERENCE (ROBOT=REFERENCE for the others)")
    out = dict.fromkeys(TRAIN_ROBOTS, bare[0]) if bare else {}
    named = [robot for _, robot, sep, _ in parsed if sep]
    for item, robot, sep, ref in parsed:  # a robot's own item overrides the bare one
        if not sep:
            continue
        if robot not in TRAIN_ROBOTS:
            names = ", ".join(TRAIN_ROBOTS)
            raise ValueError(f"--calibrate-commands {item}: {robot!r} is not a training robot ({names})")
        if named.count(robot) > 1:
            raise ValueError(f"--calibrate-commands {item}: {robot} is given twice")
        out[robot] = ref
    return out


def damped_teachers(args) -> dict[str, tuple[str, float]]:
    """``--damped-teacher`` / ``--damped-above`` as {robot: (checkpoint, D)}; a one-line ``ValueError`` when bad."""
    items = teacher_args(args.damped_teacher, TRAIN_ROBOTS, "a training robot", flag="--damped-teacher")
    if args.damped_above is not None and not items:
        raise ValueError("--damped-above splits the states of a --damped-teacher: give one")
    given = 1.0 if args.damped_above is None else args.damped_above
    above = number("--damped-above", given, 0.0, 100.0, unit="N m s/rad")
    out = {}
    for item in items:
        robot, _, path = item.partition("=")
        if robot in out:
            raise ValueError(f"--damped-teacher {item}: {robot} already has one")
        out[robot] = (path, float(above))
    return out


def find_teachers(folder: str, explicit: list[str], robots) -> dict[str, str]:
    from unilegs.training.train import latest_checkpoint

    found = {}
    for robot in robots:
        for run in (Path(folder) / robot, Path(folder) / f"{robot}-cpu"):
            ckpt = latest_checkpoint(run)
            if ckpt is not None:
                found[robot] = str(ckpt)
                break
    for item in explicit:
        robot, _, path = item.partition("=")
        found[robot] = path
    return found


def collect_main(args) -> int:
    from unilegs.training.distill import collect

    why = _check_devices("collect", args.engine, args.device)
    if why:
        print(why, file=sys.stderr)
        return 2
    try:
        explicit = teacher_args(args.teacher, TRAIN_ROBOTS, "a training robot")  # go2 is never distilled
        teachers = find_teachers(args.teachers, explicit, TRAIN_ROBOTS)
        damped = damped_teachers(args)
        calibrate = calibrations(args.calibrate_commands)
    except ValueError as e:
        print(f"unilegs-train collect: {e}", file=sys.stderr)
        return 2
    missing = [r for r in TRAIN_ROBOTS if r not in teachers]
    if missing:
        print(
            f"unilegs-train collect: no teacher for {missing} (train them with unilegs-train teacher)", file=sys.stderr
        )
        if not teachers:
            return 2
    try:  # every teacher loads before anything is written or minutes of rollouts spent on the others
        _check_teachers(teachers, damped, calibrate=calibrate, named=named_robots(args.calibrate_commands))
        output_file("--out", Path(args.out) / f"{next(iter(teachers))}.npz")
    except (OSError, ValueError) as e:
        print(f"unilegs-train collect: {e}", file=sys.stderr)
        return 2
    p = DISTILL_PRESETS[args.preset]
    Path(args.out).mkdir(parents=True, exist_ok=True)
    for robot, ckpt in teachers.items():
        split = damped.get(robot)
        data = collect(
            ckpt,
            p.pairs,
            p.collect_envs,
            args.seed,
            engine=args.engine,
            device=args.device,
            damped=split,
            calibrate=calibrate.get(robot),
        )
        data.save(Path(args.out) / f"{robot}.npz")
        also = f" (and {split[0]} at joint damping >= {split[1]:g})" if split else ""
        print(f"unilegs-train collect: {robot}: {len(data.obs)} pairs from {ckpt}{also}")
    return 0


def _check_teachers(
    teachers: dict[str, str],
    damped: dict[str, tuple[str, float]] | None = None,
    env_overrides: dict | None = None,
    calibrate: dict[str, str] | None = None,
    named: set[str] | None = None,
) -> None:
    """Load every {robot: checkpoint} (and damped teacher) once, so a missing or foreign one is a one-line
    ``ValueError`` up front; ``calibrate`` ({robot: reference}): calibrate those (seconds a teacher, the rollout
    config's notes silenced), so one that cannot be is too; ``named``: robots given as ROBOT=REFERENCE, refused
    without a teacher."""
    import contextlib
    import io

    from unilegs.training.distill import load_labeller
    from unilegs.training.evaluate import load_robot_teacher

    for robot, ckpt in teachers.items():
        load_robot_teacher(robot, ckpt)
    for robot, split in (damped or {}).items():
        if robot not in teachers:
            raise ValueError(f"--damped-teacher {robot}={split[0]}: {robot} has no teacher for the other states")
        load_labeller(teachers[robot], split, env_overrides)
    missing = sorted((named or set()) - set(teachers))
    if missing:
        raise ValueError(f"--calibrate-commands {missing[0]}={(calibrate or {})[missing[0]]}: it has no teacher")
    for robot, ref in (calibrate or {}).items():
        if robot in teachers:
            with contextlib.redirect_stderr(io.StringIO()):  # the error is the line that matters, not a note
                load_labeller(teachers[robot], (damped or {}).get(robot), env_overrides, ref, log=lambda _: None)


def _dagger_overrides(items: list[str]) -> dict:
    """``--dagger-set`` items as a nested dict, checked against the training config's schema (a typo is one line)."""
    from unilegs.training.presets import deep_merge, load_config, parse_set, validate

    over = parse_set(items)
    if over:
        base = load_config("cpu")
        validate(deep_merge(base, over), base, where="--dagger-set")
    return over


def student_main(args) -> int:
    from unilegs.training.sim import resolve_device

    sim_device = args.device if args.engine == "warp" else "cpu"  # batch rollouts run on CPU threads
    why = _check_devices("student", args.engine, sim_device, args.device)
    try:  # before any training: DAgger's teachers are training robots' (the test robot is never distilled)
        teacher_args(args.teacher, TRAIN_ROBOTS, "a training robot")
        damped = damped_teachers(args)
        if damped and not args.dagger:
            raise ValueError("--damped-teacher labels DAgger's rollouts: give --dagger (or use it with collect)")
        if args.calibrate_commands and not args.dagger:
            raise ValueError("--calibrate-commands calibrates DAgger's labels: give --dagger (or use it with collect)")
        rollout_over = _dagger_overrides(args.dagger_set)
        calibrate = calibrations(args.calibrate_commands)
        for flag in ("epochs", "dagger_rounds", "dagger_epochs", "dagger_envs"):
            if getattr(args, flag) is not None:  # 0 would silently fall back to the preset, -1 crash later
                number(f"--{flag.replace('_', '-')}", getattr(args, flag), 1, 100_000, integer=True)
        if args.lr is not None:  # argparse takes "nan" and "inf" as floats
            number("--lr", args.lr, 0.0, 1.0, lo_open=True)
    except ValueError as e:
        why = why or f"unilegs-train student: {e}"
    if why:
        print(why, file=sys.stderr)
        return 2
    device = resolve_device(args.device)
    files = sorted(Path(args.data).glob("*.npz"))
    datasets = []
    for f in files:
        try:
            datasets.append(RobotData.load(f))
        except Exception as e:  # RobotData's checks; numpy: ValueError, OSError, BadZipFile, KeyError
            why = (str(e).splitlines() or [type(e).__name__])[0]
            if not why.startswith(str(f)):
                why = f"{f}: not a pairs file from unilegs-train collect ({why})"
            print(f"unilegs-train student: {why}", file=sys.stderr)
            return 2
    datasets = [d for d in datasets if d.robot != TEST_ROBOT]
    if not datasets:
        print(f"unilegs-train student: no datasets in {args.data} (run unilegs-train collect)", file=sys.stderr)
        return 2
    if args.dagger:  # DAgger's teachers load before minutes of offline training, not after
        try:
            found = find_teachers(args.teachers, args.teacher, [d.robot for d in datasets])
            _check_teachers(found, damped, rollout_over, calibrate, named_robots(args.calibrate_commands))
        except ValueError as e:
            print(f"unilegs-train student: {e}", file=sys.stderr)
            return 2
    p = DISTILL_PRESETS[args.preset]
    epochs, lr = args.epochs or p.epochs, args.lr or p.lr
    model, history, best_val, seconds, which = None, [], float("nan"), 0.0, "offline"  # which: what best_val is of
    if args.init:
        try:
            model, meta = load_student(args.init)
        except CheckpointError as e:
            print(f"unilegs-train student: {e}", file=sys.stderr)
            return 2
        if model.kind != args.kind:
            print(
                f"unilegs-train student: --init {args.init} is a {model.kind} student, not {args.kind}", file=sys.stderr
            )
            return 2
        history, best_val = meta.get("history", []), meta.get("best_val_mse", best_val)
    # what will train: --init's own network (not the preset's size), and with --dagger no offline epochs
    size = model.hparams if model is not None else (p.students[args.kind] or "(paper size)")
    stages = "DAgger only, from --init" if args.init and args.dagger else f"{epochs} epochs"
    print(
        f"unilegs-train student: {args.kind} {size} on {[d.robot for d in datasets]}, "
        f"{sum(len(d.obs) for d in datasets)} pairs, {stages}"
    )
    if not (args.init and args.dagger):
        res = distill(
            datasets,
            kind=args.kind,
            epochs=epochs,
            batch_size=p.batch_size,
            lr=lr,
            patience=p.patience,
            seed=args.seed,
            hparams=p.students[args.kind],
            model=model,
            descriptor_noise=p.descriptor_noise,
            device=device,
        )
        model, history, best_val, seconds = res.model, history + res.history, res.best_val, res.seconds
    if args.dagger:
        teachers = find_teachers(args.teachers, args.teacher, [d.robot for d in datasets])
        t0 = time.perf_counter()
        dagger_history: list[dict] = []
        rounds = args.dagger_rounds or p.dagger_rounds
        envs, dagger_epochs = args.dagger_envs or p.collect_envs, args.dagger_epochs or max(2, epochs // 4)
        model, datasets = dagger(
            model,
            datasets,
            teachers,
            rounds,
            p.dagger_pairs,
            envs,
            dagger_epochs,
            p.batch_size,
            lr * 0.5,
            args.seed,
            descriptor_noise=p.descriptor_noise,
            device=device,
            engine=args.engine,
            sim_device=sim_device,
            env_overrides=rollout_over,
            damped=damped,
            calibrate=calibrate,
            history=dagger_history,
        )
        seconds += time.perf_counter() - t0
        # the saved model is the last round's best-validation one: its figure, not --init's offline one
        history = history + dagger_history
        best_val = min(h["val_mse"] for h in dagger_history if h["dagger_round"] == rounds)
        which = f"DAgger round {rounds}"
    out = Path(args.out or f"runs/distill/{args.kind}{'_dagger' if args.dagger else ''}.pt")
    out.parent.mkdir(parents=True, exist_ok=True)
    save_student(
        model,
        out,
        [d.robot for d in datasets],
        {
            "best_val_mse": best_val,
            "history": history,
            "dagger": args.dagger,
            "init": args.init,
            "lr": lr,
            "dagger_env_overrides": rollout_over,
            "damped_teachers": {r: {"checkpoint": c, "above": d} for r, (c, d) in damped.items()},
            "calibrate_commands": calibrate,
        },
    )
    print(f"unilegs-train student: wrote {out} (best val mse {best_val:.5f}, {which}, {seconds:.0f} s)")
    return 0


def add_terrain_args(p) -> None:
    """``--terrain`` and ``--difficulty``, as every evaluation command takes them."""
    p.add_argument(
        "--terrain",
        choices=TERRAIN_KINDS,
        default="flat",
        help="flat, mixed (every tile type) or one tile type, at --difficulty (default flat)",
    )
    p.add_argument(
        "--difficulty",
        choices=tuple(DIFFICULTY),
        default="medium",
        help="fixed terrain difficulty; medium = slopes 15 deg, steps 0.15 x leg, rough 4 cm, gaps 0.3 m",
    )


def add_reward_arg(p) -> None:
    """``--reward``: which return an evaluation scores (``evaluate.REWARDS``)."""
    from unilegs.training.evaluate import REWARDS

    p.add_argument(
        "--reward",
        choices=REWARDS,
        default="training",
        help="the return scored: training (the cpu preset's training reward: Table II plus the CPU-scale shaping "
        "extras feet_air_time, swing_height, stand_still) or paper (Table II's terms alone); default training",
    )


def eval_parser(sub) -> None:

    e = sub.add_parser("student", help="normalized reward of students vs teachers (the paper's Table III)")
    e.add_argument("--students", nargs="+", required=True, help="student checkpoints (.pt)")
    _teacher_args(e)
    e.add_argument(
        "--episodes",
        type=int,
        default=8,
        help="episodes per command (default 8: 64 a row; at 16 a row a mixed-terrain row moves by more than the "
        "targets' margins from seed to seed); the table gives each value's standard error",
    )
    e.add_argument("--seed", type=int, default=0)
    add_terrain_args(e)
    add_reward_arg(e)
    e.add_argument(
        "--model",
        action="append",
        default=[],
        metavar="[ROBOT=]MODEL",
        help=f"add a row for ROBOT (default {TEST_ROBOT}) on a model file: menagerie (MuJoCo Menagerie's own, found "
        "through MENAGERIE_ROOT) or an MJCF path (joints by name, its own joint dynamics); normalised by ROBOT's "
        "teacher on the same model (on --terrain: the file's floor is replaced); repeatable",
    )
    e.add_argument(
        "--held-out",
        nargs="*",
        choices=TRAIN_ROBOTS,
        metavar="ROBOT",
        help="add rows for the held-out variants of these training robots' families (none named: every training "
        "robot with a teacher), each normalised by its robot's teacher on the same variant; the family is the "
        "[family] table of that teacher's config.toml, which must have enabled = true",
    )
    e.add_argument("--out", default="runs/distill/table3", help="writes <out>.md, <out>.json and <out>.png")


def eval_student_main(args) -> int:
    """Table III; a bad choice is one line and exit code 2, checked before any evaluation, and nothing is written."""
    try:
        out = Path(args.out)
        for suffix in (".md", ".json", ".png"):  # before any evaluation: a bad --out must not cost the table
            output_file(
                "--out", out.with_suffix(suffix), suffix, [*args.students, *(t.split("=", 1)[-1] for t in args.teacher)]
            )
        students = {Path(path).stem: load_student(path)[0] for path in args.students}
        teachers, rows = table_plan(args)
        table = normalized_rewards(
            students,
            {robot: act for robot, (_, act, _) in teachers.items()},
            rows,
            args.episodes,
            args.seed,
            args.terrain,
            args.difficulty,
            args.reward,
        )
    except (OSError, ValueError) as e:  # CheckpointError, DescriptionError and ConfigError too
        print(f"unilegs-eval: {e}", file=sys.stderr)
        return 2
    where = args.terrain if args.terrain == "flat" else f"{args.terrain} ({args.difficulty})"
    if args.reward != "training":
        where += f", {args.reward} reward"
    md = format_table(table, list(students))
    caption = (
        f"Table III on {where}: {args.episodes} episode(s) per command, seed {args.seed}; each row's student return "
        "/ the return of that row's robot teacher on the same robot (variant) and model"
    )
    if args.episodes >= 2:
        caption += (
            "; ± one standard error over the row's episodes (paired with the teacher's, stratified by command; an "
            "average's takes its rows as independent)"
        )
    if len(students) >= 2:
        caption += "; the last column is the first student minus the second on the same episodes"
        caption += ", * where it exceeds twice its standard error" if args.episodes >= 2 else ""
    print(md)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".md").write_text(f"{caption}\n\n{md}\n")
    out.with_suffix(".json").write_text(json.dumps(table, indent=2))
    bar_plot(table, list(students), out.with_suffix(".png"), where)
    print(f"unilegs-eval: wrote {out.with_suffix('.md')}, .json, .png")
    return 0


def table_plan(args) -> tuple[dict, list]:
    """The loaded teachers ({robot: (desc, act_fn, config)}) and the rows of the table ``args`` asks for; a
    one-line ``ValueError`` for anything that cannot run, before any evaluation."""
    from unilegs.training.distill import held_out_rows, model_row, robot_row
    from unilegs.training.evaluate import load_robot_teacher

    if args.episodes < 1:
        raise ValueError("--episodes must be >= 1")
    models = [model_arg(m) for m in args.model]
    robots = [*TRAIN_ROBOTS, TEST_ROBOT]
    paths = find_teachers(args.teachers, teacher_args(args.teacher, robots), robots)
    held = list(args.held_out or [])
    for robot in dict.fromkeys([r for r, _ in models] + held):
        if robot not in paths:
            raise ValueError(f"no teacher for {robot} to normalise its rows (give --teacher {robot}=CHECKPOINT)")
    teachers = {robot: load_robot_teacher(robot, path) for robot, path in paths.items()}
    if args.held_out == []:  # bare --held-out: every training robot whose teacher trained on a family
        held = [r for r in TRAIN_ROBOTS if r in teachers and _family_enabled(teachers[r][2])]
        if not held:
            raise ValueError(
                "--held-out: no training robot's teacher trained on a morphology family ([family] enabled = true in "
                "the config.toml beside its checkpoint); give family-trained teachers with --teacher ROBOT=CHECKPOINT"
            )
    rows = [robot_row(r, teachers[r][0]) for r in robots if r in teachers]
    for robot in held:
        config = Path(paths[robot]).parent / "config.toml"
        where = str(config) if config.is_file() else f"the cpu preset (no config.toml beside {paths[robot]})"
        rows += held_out_rows(robot, teachers[robot][0], teachers[robot][2].get("family"), where)
    rows += [
        model_row(robot, teachers[robot][0], model, args.terrain, args.difficulty)
        for robot, model in dict.fromkeys(models)
    ]
    missing = [r for r in robots if r not in paths]
    if missing:  # a note, once everything asked for is known to run
        print(f"unilegs-eval: no teacher to normalise {missing}; those rows are left out", file=sys.stderr)
    return teachers, rows


def _family_enabled(run_cfg: dict) -> bool:
    from unilegs.training.families import family_config
    from unilegs.training.presets import ConfigError

    try:
        return family_config(run_cfg.get("family")).enabled
    except ConfigError:  # a bad [family] table: named robots say so (held_out_rows); bare --held-out skips it
        return False


def model_arg(item: str) -> tuple[str, str]:
    """``[ROBOT=]MODEL`` -> (robot, model); the robot defaults to the test robot."""
    from unilegs.training.distill import ROBOT_NAMES

    robot, sep, model = item.partition("=")
    robot, model = (robot, model) if sep else (TEST_ROBOT, item)
    if robot not in ROBOT_NAMES:
        raise ValueError(f"--model {item}: {robot!r} is not a robot of the table ({', '.join(ROBOT_NAMES)})")
    if model in ("", "builtin"):
        raise ValueError(f"--model {item}: give menagerie or an MJCF file (the builtin model's rows are always there)")
    return robot, model


def teacher_args(
    items: list[str], robots: list[str], what: str = "a robot of the table", flag: str = "--teacher"
) -> list[str]:
    """``--teacher robot=checkpoint`` items, refused in one line when they are not that or name another robot."""
    for item in items:
        robot, sep, path = item.partition("=")
        if not sep or not path:
            raise ValueError(f"{flag} {item}: give robot=checkpoint")
        if robot not in robots:
            raise ValueError(f"{flag} {item}: {robot!r} is not {what} ({', '.join(robots)})")
    return items


def bar_plot(table: dict, students: list[str], path: Path, where: str = "") -> None:
    """Grouped bars of normalized reward per row (Table III), the teacher's level as a dashed line."""
    from unilegs.training.plot import grouped_bars

    grouped_bars(
        {r: {s: table[r][s] for s in students} for r in table},
        path,
        "normalized reward",
        f"Table III{f' ({where})' if where else ''}: student return / teacher return",
        reference=1.0,
    )
