"""Table III of several student pairs side by side, from the JSON files ``unilegs-eval student --out`` writes:
Transformer / MLP per row, the averages as the table computes them (the mean of the rows), a row's falls of 64.
    python compare.py LABEL=TABLE.json:TF_NAME:MLP_NAME ...   (markdown on stdout)"""

import json
import sys

import numpy as np

from unilegs.training.distill import ROBOT_NAMES as NAMES
from unilegs.training.distill import TRAIN_ROBOTS as ROWS


def cells(path: str, tf: str, mlp: str) -> dict[str, str]:
    t = json.load(open(path))
    held = sorted(k for k in t if "#held_out" in k)

    def pair(keys: list[str]) -> str:
        a, b = (float(np.mean([t[k][s] for k in keys])) for s in (tf, mlp))
        falls = [
            sum(round(t[k][f"{s}_fall_rate"] * len(t[k][f"{s}_episode_returns"])) for k in keys) for s in (tf, mlp)
        ]
        mark = "**" if a > b else ""
        fell = f" ({falls[0]} / {falls[1]} falls)" if any(falls) else ""
        return f"{mark}{a:.3f}{mark} / {b:.3f}{fell}"

    out = {NAMES[r]: pair([r]) for r in ROWS}
    out["average, training"] = pair(list(ROWS))
    out["A1 held-out average"] = pair(held)
    out["Go2 builtin"] = pair(["go2"])
    out["Go2 Menagerie"] = pair(["go2@menagerie"])
    return out


cols = []
for arg in sys.argv[1:]:
    label, _, spec = arg.partition("=")
    cols.append((label, cells(*spec.split(":"))))
print("| row | " + " | ".join(label for label, _ in cols) + " |")
print("|---|" + "---|" * len(cols))
for row in cols[0][1]:
    print(f"| {row} | " + " | ".join(c[row] for _, c in cols) + " |")
