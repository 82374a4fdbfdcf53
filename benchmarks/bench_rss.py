"""RSS of a long real-time run: ``unilegs-run --hal sim`` (the shipped student walking, recording to MCAP) in a child
process, its resident set sampled from ``/proc/<pid>/status`` every ``--every`` seconds.

    python benchmarks/bench_rss.py --minutes 30            # the issue's figure: growth must stay < 0.5 MB
    python benchmarks/bench_rss.py --minutes 2 --every 10  # a quick look

Prints one line per sample (minutes, RSS MB, growth since the first sample after ``--warmup``), then the growth over
the measured span and a least-squares slope in MB/hour. The warm-up (default 60 s) excludes start-up: imports,
onnxruntime's arenas, the first MCAP chunks. Runs the installed ``unilegs-run``; pass extra flags after ``--``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--every", type=float, default=60.0, help="seconds between samples (default 60)")
    ap.add_argument("--warmup", type=float, default=60.0, help="seconds before the first counted sample")
    ap.add_argument("--record", help="MCAP path (default: a temporary file, deleted afterwards)")
    ap.add_argument("extra", nargs="*", help="more unilegs-run flags (after --)")
    args = ap.parse_args(argv)
    tmp = tempfile.TemporaryDirectory()
    record = args.record or str(Path(tmp.name) / "rss.mcap")
    seconds = args.warmup + args.minutes * 60.0
    cmd = [
        sys.executable,
        "-m",
        "unilegs.runtime.cli",
        "--hal",
        "sim",
        "--cmd",
        "0.5,0,0",
        "--duration",
        f"{seconds + 5:.0f}",
        "--record",
        record,
        *args.extra,
    ]
    print("running:", " ".join(cmd), flush=True)
    # the child's console goes to a file: a pipe nobody reads fills after ~8 minutes of "safety limit" lines and
    # then blocks the control loop on print() (the first 30-minute run here ended in an overrun DAMP that way)
    log_path = Path(tmp.name) / "run.log"
    log = open(log_path, "w")  # noqa: SIM115 - closed below
    child = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, text=True)
    t0 = time.monotonic()
    time.sleep(args.warmup)
    samples: list[tuple[float, float]] = []
    while child.poll() is None:
        t = time.monotonic() - t0
        rss = rss_mb(child.pid)
        if rss is None:
            break
        samples.append((t, rss))
        print(f"  t {t / 60:6.2f} min   RSS {rss:8.2f} MB   growth {rss - samples[0][1]:+7.3f} MB", flush=True)
        if t >= seconds:
            break
        time.sleep(min(args.every, max(seconds - t, 0.1)))
    child.wait(timeout=120)
    log.close()
    out = log_path.read_text()
    tail = [line for line in out.splitlines() if line.startswith("  ") or "FAULT" in line]
    print("\n".join(tail[-14:]))
    if len(samples) < 2:
        print("not enough samples (the run ended early?)")
        return 1
    t = np.array([s[0] for s in samples]) / 3600.0
    r = np.array([s[1] for s in samples])
    slope = float(np.polyfit(t, r, 1)[0])
    span = (t[-1] - t[0]) * 60.0
    print(
        f"RSS growth over {span:.1f} min after a {args.warmup:.0f} s warm-up: {r[-1] - r[0]:+.3f} MB "
        f"(first {r[0]:.2f} MB, last {r[-1]:.2f} MB, max {r.max():.2f} MB); slope {slope:+.3f} MB/hour; "
        f"child exit code {child.returncode}"
    )
    if args.record:
        print(f"recording: {record} ({Path(record).stat().st_size / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
