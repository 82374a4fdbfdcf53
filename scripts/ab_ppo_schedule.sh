#!/usr/bin/env bash
# The PPO-schedule A/B of the teachers issue: A1 from scratch on flat ground, the same seed and training-time budget,
# once with the old schedule (critic sees the whole actor history, 5 epochs) and once with the new one (the cpu
# preset's: critic sees the newest frame, 3 epochs); then tracking against wall-clock minutes, as a table and a plot.
# usage: bash scripts/ab_ppo_schedule.sh [MINUTES] [OUT_DIR]      (default 8 minutes each, runs/ab_schedule)
# Run it on a quiet machine: the comparison is per wall-clock minute.
set -euo pipefail
minutes=${1:-8} out=${2:-runs/ab_schedule}
mkdir -p "$out"
python - "$out" <<'PY'
import sys, tomllib
from pathlib import Path
import tomli_w
from importlib import resources
out = Path(sys.argv[1])
cpu = tomllib.loads(resources.files("unilegs.configs").joinpath("training", "cpu.toml").read_text())
before = {**cpu, "env": {**cpu["env"], "critic_frames": 0}, "algorithm": {**cpu["algorithm"], "num_learning_epochs": 5}}
(out / "before.toml").write_text(tomli_w.dumps(before))
(out / "after.toml").write_text(tomli_w.dumps(cpu))
PY
for arm in before after; do
  unilegs-train teacher --robot a1 --preset "$out/$arm.toml" --terrain flat --iterations 100000 --seed 0 \
    --max-minutes "$minutes" --out "$out/$arm" 2>&1 | tee "$out/$arm.log"
done
python benchmarks/curve_vs_minutes.py "$out/before.log" "$out/after.log" --labels before after \
  --plot "$out/tracking_vs_minutes.png"
