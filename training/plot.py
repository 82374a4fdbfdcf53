"""Plots with matplotlib (Agg, headless): the teachers' training curves (the paper's Fig. 2), Table III's normalized
rewards as grouped bars, and a teacher's evaluation per terrain.

Evaluations (``unilegs-eval teacher --json``) are plotted as tracking and fall rate per file, each labelled by its
terrain, difficulty, latency and dynamics. Curves are read from the TensorBoard event files that rsl_rl writes
(``Train/mean_reward`` by default); a CSV of the plotted points is written beside every curve plot.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display needed: every plot is a file
import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)
import numpy as np  # noqa: E402

from unilegs.training.presets import read_config  # noqa: E402


def read_curve(run_dir: str | Path, tag: str = "Train/mean_reward") -> tuple[np.ndarray, np.ndarray]:
    """(iterations, values) of a scalar tag in a run directory's TensorBoard events (all event files merged)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    points: dict[int, float] = {}
    for ev in sorted(Path(run_dir).glob("events.out.tfevents.*")):
        acc = EventAccumulator(str(ev), size_guidance={"scalars": 0})
        acc.Reload()
        if tag in acc.Tags().get("scalars", []):
            for e in acc.Scalars(tag):
                points[int(e.step)] = float(e.value)
    if not points:
        raise ValueError(f"no {tag!r} scalars in {run_dir}")
    steps = np.array(sorted(points))
    return steps, np.array([points[s] for s in steps])


def run_label(run_dir: str | Path) -> str:
    cfg_path = Path(run_dir) / "config.toml"
    if cfg_path.is_file():
        return str(read_config(cfg_path).get("robot", Path(run_dir).name))
    return Path(run_dir).name


def smoothed(y: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average (the first points average what exists so far)."""
    if window <= 1 or len(y) <= window:
        return y
    return np.convolve(np.pad(y, (window - 1, 0), mode="edge"), np.ones(window) / window, mode="valid")


def _save(fig: plt.Figure, out: str | Path) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out


def plot_runs(runs: list[str | Path], out: str | Path, tag: str = "Train/mean_reward", smooth: int = 10) -> Path:
    """Plot ``tag`` of every run against iterations into ``out`` (PNG) and its points into a CSV; returns the PNG."""
    curves = []
    for r in runs:
        x, y = read_curve(r, tag)
        curves.append((run_label(r), x, smoothed(y, smooth)))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.with_suffix(".csv"), "w") as f:
        f.write("run,iteration,value\n")
        for label, x, y in curves:
            f.writelines(f"{label},{int(a)},{b:.6g}\n" for a, b in zip(x, y, strict=True))
    fig, ax = plt.subplots(figsize=(7, 4), dpi=150)
    for label, x, y in curves:
        ax.plot(x, y, label=label)
    ax.set(xlabel="iteration", ylabel=tag, title="Teacher training curves")
    ax.grid(alpha=0.3)
    ax.legend()
    return _save(fig, out)


def grouped_bars(
    rows: dict[str, dict[str, float]], out: str | Path, ylabel: str, title: str, reference: float | None = None
) -> Path:
    """Bars per row (x groups) and series (colours): Table III (robots x students) or terrains x metrics."""
    names = list(rows)
    series = list(dict.fromkeys(s for r in rows.values() for s in r))
    width = 0.8 / max(len(series), 1)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.1 * len(names) + 2), 4), dpi=150)
    for k, s in enumerate(series):
        vals = [rows[n].get(s, np.nan) for n in names]
        ax.bar(np.arange(len(names)) + (k - (len(series) - 1) / 2) * width, vals, width, label=s)
    if reference is not None:
        ax.axhline(reference, color="0.4", lw=0.8, ls="--")
    ax.set_xticks(np.arange(len(names)), names, rotation=20)
    ax.set(ylabel=ylabel, title=title)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, out)


def evaluation_label(res: dict, name: str) -> str:
    """``name: mixed/medium +20ms menagerie-like`` from an evaluation's own fields."""
    terrain = res.get("terrain", "flat")
    where = terrain if terrain == "flat" else f"{terrain}/{res.get('difficulty', 'medium')}"
    extra = f" +{res['latency_ms']:g}ms" if res.get("latency_ms") else ""
    extra += f" {res['dynamics']}" if res.get("dynamics", "nominal") != "nominal" else ""
    return f"{name}: {where}{extra}"


def plot_evaluations(paths: list[str | Path], out: str | Path) -> Path:
    """Grouped bars of lin-vel tracking and fall rate, one group per evaluation JSON (the per-terrain figure)."""
    import json

    rows = {}
    for p in paths:
        try:
            res = json.loads(Path(p).read_text())
            rows[evaluation_label(res, Path(p).parent.name)] = {
                "tracking": res["tracking"],
                "fall rate": res["fall_rate"],
            }
        except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError, AttributeError) as e:
            why = f"no {e} entry" if isinstance(e, KeyError) else str(e)
            raise ValueError(f"{p}: not an evaluation from unilegs-eval teacher --json ({why})") from None
    return grouped_bars(rows, out, "fraction", "Teacher evaluation per terrain, latency and dynamics")
