"""Session 12: the README's Table III rows from two ``unilegs-eval student`` JSON files (flat, mixed).

    python benchmarks/results/session12_saturation/table3_rows.py FLAT.json MIXED.json

Per row: flat Transformer / MLP, mixed Transformer / MLP, and mixed falls (teacher / Transformer / MLP) of the row's
episodes; the held-out variants as their average (lowest in brackets) and their falls summed.
"""

from __future__ import annotations

import json
import sys

from unilegs.training.evaluate import DEFAULT_COMMANDS

NAMES = {
    "a1": "A1 (a1-agile teacher)",
    "aliengo": "Aliengo",
    "anymal": "ANYmal",
    "hexapod": "6-legged",
    "octopod": "8-legged",
    "go2": "Go2 (test, builtin model)",
    "go2@menagerie": "Go2 (test, Menagerie's `scene_mjx.xml`, `--model menagerie`)",
}
TRAIN = ("a1", "aliengo", "anymal", "hexapod", "octopod")


def episodes(r: dict) -> int:
    # a file written before per-command results: the default commands
    return len(r.get("teacher_per_command") or DEFAULT_COMMANDS) * r["episodes"]


def falls(r: dict, who: str) -> int:
    return round(r[f"{who}_fall_rate"] * episodes(r))


def main() -> None:
    flat, mixed = (json.load(open(p)) for p in sys.argv[1:3])
    # the two students, in the file's order (Transformer first)
    t, m = (k[: -len("_fall_rate")] for k in mixed["a1"] if k.endswith("_fall_rate") and not k.startswith("teacher"))

    def pair(d: dict, keys: list[str], how=lambda v: sum(v) / len(v)) -> str:
        return f"{how([d[k][t] for k in keys]):.3f} / {how([d[k][m] for k in keys]):.3f}"

    def row(name: str, keys: list[str], extra: str = "") -> str:
        fell = " / ".join(str(sum(falls(mixed[k], w) for k in keys)) for w in ("teacher", t, m))
        return f"| {name} | {pair(flat, keys)}{extra and extra[0]} | {pair(mixed, keys)}{extra and extra[1]} | {fell}"

    print(f"| row | flat | mixed, medium | mixed falls (teacher / T / MLP, of {episodes(mixed['a1'])}) |")
    print("|---|---|---|---|")
    for key in TRAIN:
        print(row(NAMES[key], [key]) + " |")
    print(f"| *average, training* | {pair(flat, list(TRAIN))} | {pair(mixed, list(TRAIN))} | |")
    held = [k for k in mixed if mixed[k]["kind"] == "held_out"]
    lowest = tuple(f" (lowest {pair(d, held, min)})" for d in (flat, mixed))
    name = f"A1 held-out variants ({len(held)}, never trained on), average"
    print(row(name, held, lowest) + f" of {sum(episodes(mixed[k]) for k in held)} |")
    for key in ("go2", "go2@menagerie"):
        print(row(NAMES[key], [key]) + " |")


if __name__ == "__main__":
    main()
