"""Command lines: ``unilegs-train teacher|collect|student|plot`` and ``unilegs-eval teacher|student``.

Distillation (``collect``, ``student``, ``unilegs-eval student``) lives in ``distill_cli.py``.

    unilegs-train teacher --robot a1 [--preset cpu|paper] [--iterations N] [--max-minutes M] [--resume]
                          [--terrain flat|mixed|TILE] [--out DIR] [--seed S] [--envs N] [--set SECTION.KEY=VALUE]
                          [--engine batch|warp] [--device cpu|cuda]
    unilegs-train plot --runs DIR [DIR ...] [--out PNG] [--tag Train/mean_reward]
    unilegs-eval teacher --robot a1 --checkpoint PATH [--terrain flat|mixed|TILE] [--difficulty easy|medium|hard]
                         [--model builtin|menagerie|MODEL.xml] [--held-out]
                         [--latency-ms MS] [--dynamics nominal|menagerie-like] [--episodes N] [--seed S] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import pickle
import sys
from pathlib import Path

from unilegs.checks import OneLineParser, number, output_file
from unilegs.robot import available_robots
from unilegs.training.sim import DEVICES, ENGINES
from unilegs.training.terrain import TERRAIN_KINDS


def _train_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="unilegs-train", description="Train UniLegs teachers (PPO) and plot runs.")
    sub = p.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("teacher", help="train a PPO teacher for one robot")
    t.add_argument("--robot", required=True, choices=available_robots())
    t.add_argument("--preset", default="cpu", help="cpu | paper | path to a .toml preset (default cpu)")
    t.add_argument("--iterations", type=int, default=None, help="PPO iterations (default: the preset's)")
    t.add_argument("--resume", action="store_true", help="continue the newest checkpoint in --out")
    t.add_argument("--terrain", choices=TERRAIN_KINDS, default=None, help="default: the preset's (cpu: mixed)")
    t.add_argument("--out", default=None, help="run directory (default runs/teacher/<robot>-<preset>)")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--envs", type=int, default=None, help="number of parallel envs (default: the preset's)")
    t.add_argument("--init", default=None, help="start the actor from this teacher checkpoint (same robot)")
    t.add_argument("--engine", choices=ENGINES, default=None, help="simulator (default: the preset's, batch)")
    t.add_argument("--device", choices=DEVICES, default=None, help="warp's and PPO's device (default: cpu)")
    t.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override one config value (repeatable; TOML values), e.g. --set algorithm.entropy_coef=0.001",
    )
    t.add_argument(
        "--max-minutes",
        type=float,
        default=None,
        help="stop after this much training time (collection + learning), saving a checkpoint",
    )
    from unilegs.training.distill_cli import add_parsers

    add_parsers(sub)
    pk = sub.add_parser("pack", help="copy a run's newest teacher (actor + config only) to a small folder")
    pk.add_argument("--run", required=True, help="run directory with model_*.pt and config.toml")
    pk.add_argument("--out", required=True, help="destination folder, e.g. models/teachers/go2")
    pl = sub.add_parser("plot", help="plot training curves of runs (the paper's Fig. 2) or evaluations per terrain")
    src = pl.add_mutually_exclusive_group(required=True)
    src.add_argument("--runs", nargs="+", help="run directories (one curve each)")
    src.add_argument("--evals", nargs="+", help="unilegs-eval teacher --json files (tracking and falls, one bar each)")
    pl.add_argument("--out", default="runs/teacher_curves.png")
    pl.add_argument("--tag", default="Train/mean_reward", help="TensorBoard scalar to plot")
    pl.add_argument("--smooth", type=int, default=10, help="moving-average window (iterations)")
    return p


def train_main(argv: list[str] | None = None) -> int:
    args = _train_parser().parse_args(argv)
    if args.cmd == "teacher":
        from unilegs.training.presets import deep_merge, parse_set
        from unilegs.training.train import train

        env = {
            k: v
            for k, v in (("num_envs", args.envs), ("engine", args.engine), ("device", args.device))
            if v is not None
        }
        try:
            for flag, value in (("--envs", args.envs), ("--iterations", args.iterations)):
                if value is not None:  # 0 or -1 would crash minutes later in torch, or train nothing
                    number(flag, value, 1, 1_000_000, integer=True)
            if args.set and args.resume:
                raise ValueError("--set with --resume: a resumed run keeps its config.toml (start a new --out)")
            over = deep_merge(parse_set(args.set), {"env": env} if env else {}) or None
            run = train(
                args.robot,
                args.preset,
                args.iterations,
                args.resume,
                args.terrain,
                args.out,
                args.seed,
                over,
                max_minutes=args.max_minutes,
                init=args.init,
            )
        except (FileExistsError, FileNotFoundError, ValueError, pickle.UnpicklingError) as e:
            print(f"unilegs-train: {e}", file=sys.stderr)
            return 2
        print(f"unilegs-train: done; checkpoints and logs in {run}")
        return 0
    if args.cmd == "pack":
        from unilegs.training.train import pack_teacher

        try:
            print(f"unilegs-train pack: wrote {pack_teacher(args.run, args.out)}")
        except (OSError, ValueError) as e:
            print(f"unilegs-train pack: {e}", file=sys.stderr)
            return 2
        return 0
    if args.cmd in ("collect", "student"):
        from unilegs.training import distill_cli

        return distill_cli.collect_main(args) if args.cmd == "collect" else distill_cli.student_main(args)
    from unilegs.training.plot import plot_evaluations, plot_runs

    try:
        if args.evals:
            print(f"unilegs-train plot: wrote {plot_evaluations(args.evals, args.out)}")
            return 0
        out = plot_runs(args.runs, args.out, args.tag, args.smooth)
    except (OSError, ValueError, KeyError) as e:  # a missing or foreign file
        print(f"unilegs-train plot: {e}", file=sys.stderr)
        return 2
    print(f"unilegs-train plot: wrote {out} and {Path(out).with_suffix('.csv')}")
    return 0


def _held_out_descs(args, desc, cfg: dict) -> list:
    """(name, description) of each held-out variant of the family the teacher trained on (its run config's
    ``[family]``); one-line ``ValueError`` when it trained on none. A variant varies the builtin model, so ``--model``
    is refused."""
    from unilegs.training.families import family_config, held_out_variants

    if args.model != "builtin":
        raise ValueError("--held-out varies the builtin model: drop --model")
    fc = family_config(cfg.get("family"))
    if not fc.enabled or fc.held_out_count == 0:
        raise ValueError(
            f"--held-out: {args.checkpoint} did not train on a morphology family with held-out variants "
            "([family] enabled = true and held_out_count > 0 in the config.toml beside it)"
        )
    return [(f"{desc.name}#held_out{v.index}", v.desc) for v in held_out_variants(desc, fc)]


def _pooled(runs: list[dict], names: list[str]) -> dict:
    """One result over the episodes of every variant (means of the means: each variant has as many episodes)."""
    keys = ("return", "lin_vel_error", "yaw_rate_error", "tracking", "seconds", "fall_rate")
    out = {k: float(sum(r[k] for r in runs) / len(runs)) for k in keys}
    falls: dict[str, int] = {}
    for r in runs:
        for t, k in r["falls_by_terrain"].items():
            falls[t] = falls.get(t, 0) + k
    per_command = [
        {
            "command": c["command"],
            **{k: sum(r["per_command"][i][k] for r in runs) / len(runs) for k in c if k != "command"},
        }
        for i, c in enumerate(runs[0]["per_command"])
    ]
    return {
        **out,
        "episodes": sum(r["episodes"] for r in runs),
        "falls_by_terrain": falls,
        "per_command": per_command,
        "variant_names": names,
        "variants": runs,
    }


def _eval_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="unilegs-eval", description="Evaluate a policy on fixed seeds and commands.")
    sub = p.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("teacher", help="evaluate a teacher checkpoint (deterministic: the action mean)")
    t.add_argument("--robot", required=True, choices=available_robots())
    t.add_argument("--checkpoint", required=True)
    from unilegs.training.distill_cli import add_reward_arg, add_terrain_args, eval_parser

    add_terrain_args(t)
    add_reward_arg(t)
    t.add_argument("--latency-ms", type=float, default=0.0, help="action latency of every episode (0-100 ms)")
    t.add_argument(
        "--dynamics",
        choices=("nominal", "menagerie-like"),
        default="nominal",
        help="menagerie-like: joint damping 2, armature 0.01, frictionloss 0.2 on every leg joint",
    )
    t.add_argument(
        "--model",
        default="builtin",
        help="builtin (from the description), menagerie, or an MJCF file (joints by name, its own joint dynamics; "
        "with --terrain its floor is replaced by the terrain)",
    )
    t.add_argument(
        "--held-out",
        action="store_true",
        help="evaluate on each held-out variant of the family the teacher trained on, not on the robot itself",
    )
    t.add_argument(
        "--episodes",
        type=int,
        default=8,
        help="episodes per command (default 8: 64 episodes; a fall rate near 10 %% cannot be told from 16)",
    )
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--json", default=None, help="also write the metrics to this JSON file")
    eval_parser(sub)
    return p


def eval_main(argv: list[str] | None = None) -> int:
    args = _eval_parser().parse_args(argv)
    if args.cmd == "student":
        from unilegs.training.distill_cli import eval_student_main

        return eval_student_main(args)
    from unilegs.training.evaluate import evaluate_policy, format_result, load_robot_teacher

    try:  # missing, junk, a student's or another robot's checkpoint: one line
        desc, act, cfg = load_robot_teacher(args.robot, args.checkpoint)
    except ValueError as e:
        print(f"unilegs-eval: {e}", file=sys.stderr)
        return 2
    if not (args.episodes >= 1 and 0.0 <= args.latency_ms <= 100.0):  # also refuses nan
        print("unilegs-eval: --episodes must be >= 1 and --latency-ms in [0, 100]", file=sys.stderr)
        return 2
    try:
        if args.json:  # before minutes of evaluation: a bad path must not cost the result
            output_file("--json", args.json, ".json", [args.checkpoint])
        targets = _held_out_descs(args, desc, cfg) if args.held_out else [(desc.name, desc)]
        runs = [
            evaluate_policy(
                d,
                act,
                terrain=args.terrain,
                episodes=args.episodes,
                seed=args.seed,
                difficulty=args.difficulty,
                latency_ms=args.latency_ms,
                dynamics=args.dynamics,
                model=args.model,
                reward=args.reward,
            )
            for _, d in targets
        ]
    except (OSError, ValueError) as e:  # a model file that does not fit the robot (DescriptionError too): one line
        print(f"unilegs-eval: {e}", file=sys.stderr)
        return 2
    res = runs[0] if not args.held_out else _pooled(runs, [name for name, _ in targets])
    where = args.terrain if args.terrain == "flat" else f"{args.terrain} ({args.difficulty})"
    if args.model != "builtin":
        where += f", model {args.model}"
    if args.reward != "training":
        where += f", {args.reward} reward"
    if args.held_out:
        where += f", {len(runs)} held-out variants"
        for name, r in zip(res["variant_names"], runs, strict=True):
            print(f"  {name}: tracking {r['tracking']:.3f}, falls {r['fall_rate']:.3f}")
    extra = "".join(
        [
            f", latency {args.latency_ms:g} ms" if args.latency_ms else "",
            f", {args.dynamics} dynamics" if args.dynamics != "nominal" else "",
        ]
    )
    res.update(
        terrain=args.terrain,
        difficulty=args.difficulty,
        latency_ms=args.latency_ms,
        dynamics=args.dynamics,
        model=args.model,
        reward=args.reward,
    )
    print(format_result(f"{desc.name} teacher {args.checkpoint} on {where}{extra}", res))
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(train_main())
