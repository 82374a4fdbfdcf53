"""Training curves against wall-clock minutes, from ``unilegs-train`` logs (one line per PPO iteration).

    python benchmarks/curve_vs_minutes.py A.log B.log [--labels a b] [--metric tracking] [--every 1] [--plot out.png]

Prints the metric (a moving mean over 20 iterations) at each whole minute of every log, side by side, and the
iterations each run reached; ``--plot`` draws the curves with matplotlib.
"""

from __future__ import annotations

import argparse
import re
import sys

import numpy as np

LINE = re.compile(r"^it\s+(\d+)/\d+ .*\|\s+([\d.]+) min$")


def read_log(path: str, metric: str) -> tuple[np.ndarray, np.ndarray]:
    """(minutes, metric) per iteration line of a training log (one run: a resumed run's minutes restart)."""
    field = re.compile(rf"\|\s*{re.escape(metric).replace('_', '[ _-]')}\s+(-?[\d.]+)")
    mins, vals = [], []
    with open(path) as f:
        for line in f:
            m, v = LINE.match(line.strip()), field.search(line)
            if m and v:
                mins.append(float(m.group(2)))
                vals.append(float(v.group(1)))
    if not mins:
        raise ValueError(f"{path}: no iteration lines with {metric!r}")
    return np.array(mins), np.array(vals)


def smooth(v: np.ndarray, k: int = 20) -> np.ndarray:
    c = np.cumsum(np.insert(v, 0, 0.0))
    lo = np.maximum(np.arange(1, len(v) + 1) - k, 0)
    return (c[1:] - c[lo]) / (np.arange(1, len(v) + 1) - lo)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("logs", nargs="+")
    p.add_argument("--labels", nargs="+")
    p.add_argument("--metric", default="tracking")
    p.add_argument("--every", type=float, default=1.0, help="minutes between printed rows")
    p.add_argument("--plot")
    args = p.parse_args()
    labels = args.labels or args.logs
    if not args.every > 0:
        sys.exit("curve_vs_minutes: --every must be > 0")
    if len(labels) != len(args.logs):
        sys.exit("curve_vs_minutes: give one label per log")
    try:
        curves = [read_log(path, args.metric) for path in args.logs]
    except (OSError, ValueError) as e:
        sys.exit(f"curve_vs_minutes: {e}")
    curves = [(mins, smooth(vals)) for mins, vals in curves]
    end = max(c[0][-1] for c in curves)
    print("minutes | " + " | ".join(labels))
    for t in np.arange(args.every, end + 1e-9, args.every):
        row = []
        for mins, vals in curves:
            i = np.searchsorted(mins, t, side="right") - 1
            row.append(f"{vals[i]:.3f}" if i >= 0 and mins[-1] >= t - 1e-9 else "-")
        print(f"{t:7.1f} | " + " | ".join(row))
    for lab, (mins, vals) in zip(labels, curves, strict=True):
        print(f"{lab}: {len(mins)} iterations in {mins[-1]:.1f} min, final {args.metric} {vals[-1]:.3f}")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4))
        for lab, (mins, vals) in zip(labels, curves, strict=True):
            ax.plot(mins, vals, label=lab)
        ax.set_xlabel("training minutes (wall clock)")
        ax.set_ylabel(f"{args.metric} (20-iteration mean)")
        ax.legend()
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
        print(f"plot: {args.plot}")


if __name__ == "__main__":
    main()
