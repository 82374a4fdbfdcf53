"""Session 12: the README's Table III rows from two ``unilegs-eval student`` JSON files (flat, mixed).

    python benchmarks/results/session12_saturation/table3_rows.py FLAT.json MIXED.json

Per row: flat Transformer / MLP, mixed Transformer / MLP, and mixed falls (teacher / Transformer / MLP) of the row's
episodes; the held-out variants as their average (lowest in brackets) and their falls summed.
"""

from __future__ import annotations

import json
import sys

NAMES = {
    "a1": "A1 (a1-agile teacher)",
    "aliengo": "Aliengo",
    "anymal": "ANYmal",
    "hexapod": "6-legged",
    "octopod": "8-legged",
    "go2": "Go2 (test, builtin model)",
    "go2@menagerie": "Go2 (test, Menagerie's `scene_mjx.xml`, `--model menagerie`)",
}
T, M = "transformer", "mlp"


def falls(r: dict, key: str) -> int:
    return round(r[f"{key}_fall_rate"] * 8 * r["episodes"])  # 8 commands


def main() -> None:
    flat, mixed = (json.load(open(p)) for p in sys.argv[1:3])
    global T, M  # the two students, in the file's order (Transformer first)
    T, M = (k[: -len("_fall_rate")] for k in mixed["a1"] if k.endswith("_fall_rate") and not k.startswith("teacher"))
    n = 8 * mixed["a1"]["episodes"]
    print(f"| row | flat | mixed, medium | mixed falls (teacher / T / MLP, of {n}) |")
    print("|---|---|---|---|")
    for key in ("a1", "aliengo", "anymal", "hexapod", "octopod"):
        f, m = flat[key], mixed[key]
        print(
            f"| {NAMES[key]} | {f[T]:.3f} / {f[M]:.3f} | {m[T]:.3f} / {m[M]:.3f} | "
            f"{falls(m, 'teacher')} / {falls(m, T)} / {falls(m, M)} |"
        )
    train = ("a1", "aliengo", "anymal", "hexapod", "octopod")
    avg = [sum(d[k][s] for k in train) / 5 for d in (flat, mixed) for s in (T, M)]
    print(f"| *average, training* | {avg[0]:.3f} / {avg[1]:.3f} | {avg[2]:.3f} / {avg[3]:.3f} | |")
    held = [k for k in mixed if mixed[k]["kind"] == "held_out"]
    cells = []
    for d in (flat, mixed):
        a = [sum(d[k][s] for k in held) / len(held) for s in (T, M)]
        lo = [min(d[k][s] for k in held) for s in (T, M)]
        cells.append(f"{a[0]:.3f} / {a[1]:.3f} (lowest {lo[0]:.3f} / {lo[1]:.3f})")
    hf = [sum(falls(mixed[k], s) for k in held) for s in ("teacher", T, M)]
    print(
        f"| A1 held-out variants ({len(held)}, never trained on), average | {cells[0]} | {cells[1]} | "
        f"{hf[0]} / {hf[1]} / {hf[2]} of {n * len(held)} |"
    )
    for key in ("go2", "go2@menagerie"):
        f, m = flat[key], mixed[key]
        print(
            f"| {NAMES[key]} | {f[T]:.3f} / {f[M]:.3f} | {m[T]:.3f} / {m[M]:.3f} | "
            f"{falls(m, 'teacher')} / {falls(m, T)} / {falls(m, M)} |"
        )


if __name__ == "__main__":
    main()
