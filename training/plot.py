"""Training curves of several runs (the paper's Fig. 2: mean reward per iteration, one curve per robot) to a PNG.

Reads the TensorBoard event files that rsl_rl writes (``Train/mean_reward`` by default). Uses matplotlib when it is
installed (``pip install matplotlib``; optional); otherwise draws the plot itself with numpy and writes the PNG with
zlib, so plotting never needs an extra dependency. A CSV of the plotted points is written beside the PNG.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from unilegs.training.presets import read_config

COLORS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
          (227, 119, 194), (127, 127, 127)]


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
        cfg = read_config(cfg_path)
        return str(cfg.get("robot", Path(run_dir).name))
    return Path(run_dir).name


def plot_runs(runs: list[str | Path], out: str | Path, tag: str = "Train/mean_reward", smooth: int = 10) -> Path:
    """Plot ``tag`` of every run against iterations into ``out`` (PNG); returns the path."""
    curves = []
    for r in runs:
        x, y = read_curve(r, tag)
        if smooth > 1 and len(y) > smooth:
            k = np.ones(smooth) / smooth
            y = np.convolve(np.pad(y, (smooth - 1, 0), mode="edge"), k, mode="valid")
        curves.append((run_label(r), x, y))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.with_suffix(".csv"), "w") as f:
        f.write("run,iteration,value\n")
        for label, x, y in curves:
            f.writelines(f"{label},{int(a)},{b:.6g}\n" for a, b in zip(x, y, strict=True))
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        _raster_plot(curves, out, tag)
        return out
    fig, ax = plt.subplots(figsize=(7, 4), dpi=150)
    for i, (label, x, y) in enumerate(curves):
        ax.plot(x, y, label=label, color=np.array(COLORS[i % len(COLORS)]) / 255)
    ax.set_xlabel("iteration")
    ax.set_ylabel(tag)
    ax.set_title("Teacher training curves")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out


# ---- a dependency-free fallback: numpy raster + a 3x5 pixel font + zlib PNG ---------------------------------------
_FONT = {  # 3x5 glyphs, rows top to bottom, 3 bits each
    "0": "111101101101111", "1": "010110010010111", "2": "111001111100111", "3": "111001111001111",
    "4": "101101111001001", "5": "111100111001111", "6": "111100111101111", "7": "111001001001001",
    "8": "111101111101111", "9": "111101111001111", ".": "000000000000010", "-": "000000111000000",
    "_": "000000000000111", "/": "001001010100100", " ": "000000000000000", ":": "000010000010000",
    "a": "010101111101101", "b": "110101110101110", "c": "011100100100011", "d": "110101101101110",
    "e": "111100110100111", "f": "111100110100100", "g": "011100101101011", "h": "101101111101101",
    "i": "111010010010111", "j": "001001001101010", "k": "101101110101101", "l": "100100100100111",
    "m": "101111111101101", "n": "110101101101101", "o": "010101101101010", "p": "110101110100100",
    "q": "010101101110011", "r": "110101110101101", "s": "011100010001110", "t": "111010010010010",
    "u": "101101101101111", "v": "101101101101010", "w": "101101111111101", "x": "101101010101101",
    "y": "101101010010010", "z": "111001010100111",
}


def _text(img: np.ndarray, x: int, y: int, s: str, color: tuple[int, int, int], scale: int = 2) -> None:
    for ch in s.lower():
        g = _FONT.get(ch, _FONT[" "])
        for r in range(5):
            for c in range(3):
                if g[r * 3 + c] == "1":
                    y0, x0 = y + r * scale, x + c * scale
                    img[y0:y0 + scale, x0:x0 + scale] = color
        x += 4 * scale


def _line(img: np.ndarray, x0: float, y0: float, x1: float, y1: float, color: tuple[int, int, int]) -> None:
    n = int(max(abs(x1 - x0), abs(y1 - y0))) + 1
    xs = np.linspace(x0, x1, n).round().astype(int)
    ys = np.linspace(y0, y1, n).round().astype(int)
    h, w = img.shape[:2]
    for dx in (0, 1):
        ok = (xs + dx >= 0) & (xs + dx < w) & (ys >= 0) & (ys < h)
        img[ys[ok], xs[ok] + dx] = color


def _raster_plot(curves: list, out: Path, tag: str, w: int = 900, h: int = 520) -> None:
    img = np.full((h, w, 3), 255, dtype=np.uint8)
    left, right, top, bottom = 80, w - 170, 40, h - 50
    xmax = max(float(x.max()) for _, x, _ in curves) or 1.0
    ymin = min(float(y.min()) for _, _, y in curves)
    ymax = max(float(y.max()) for _, _, y in curves)
    if ymax - ymin < 1e-9:
        ymax = ymin + 1.0
    px = lambda v: left + (right - left) * v / xmax  # noqa: E731
    py = lambda v: bottom - (bottom - top) * (v - ymin) / (ymax - ymin)  # noqa: E731
    grey = (200, 200, 200)
    for k in range(6):
        yv = ymin + (ymax - ymin) * k / 5
        _line(img, left, py(yv), right, py(yv), grey)
        _text(img, 5, int(py(yv)) - 5, f"{yv:.3g}", (0, 0, 0))
        xv = xmax * k / 5
        _line(img, px(xv), top, px(xv), bottom, grey)
        _text(img, int(px(xv)) - 10, bottom + 10, f"{int(xv)}", (0, 0, 0))
    _line(img, left, bottom, right, bottom, (0, 0, 0))
    _line(img, left, top, left, bottom, (0, 0, 0))
    _text(img, left, 10, f"{tag} vs iteration", (0, 0, 0))
    for i, (label, x, y) in enumerate(curves):
        c = COLORS[i % len(COLORS)]
        for a in range(len(x) - 1):
            _line(img, px(x[a]), py(y[a]), px(x[a + 1]), py(y[a + 1]), c)
        _line(img, right + 15, top + 12 + 22 * i, right + 40, top + 12 + 22 * i, c)
        _text(img, right + 48, top + 7 + 22 * i, label, c)
    _write_png(out, img)


def _write_png(path: Path, img: np.ndarray) -> None:
    h, w, _ = img.shape
    raw = b"".join(b"\x00" + img[r].tobytes() for r in range(h))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    path.write_bytes(png)
