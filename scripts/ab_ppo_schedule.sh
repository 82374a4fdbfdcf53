#!/usr/bin/env bash
# PPO-schedule A/B of the teachers issue: A1 from scratch on flat ground, the same seed and training-time budget per
# arm, then training tracking against wall-clock minutes as a table and a plot (benchmarks/curve_vs_minutes.py).
# usage: bash scripts/ab_ppo_schedule.sh [MINUTES] [OUT_DIR] [NAME='KEY=VALUE KEY=VALUE' ...]
#   default arms: before (the schedule until session 4: critic sees the whole actor history, 5 epochs) and after
#   (the cpu preset as it is). Each arm is the cpu preset plus its --set overrides, e.g.
#   bash scripts/ab_ppo_schedule.sh 8 runs/ab_critic after= 'small=critic.hidden_dims=[128,128,64]'
# Run it on a quiet machine: the comparison is per wall-clock minute.
set -euo pipefail -f  # -f: no globbing of the overrides ([128,128,64])
minutes=${1:-8} out=${2:-runs/ab_schedule}
shift $(( $# < 2 ? $# : 2 ))
arms=("$@")
[ ${#arms[@]} -gt 0 ] || arms=("before=env.critic_frames=0 algorithm.num_learning_epochs=5" "after=")
mkdir -p "$out"
names=() logs=()
for arm in "${arms[@]}"; do
  name=${arm%%=*} sets=()
  if [ -e "$out/$name" ]; then
    echo "ab_ppo_schedule.sh: $out/$name exists (an earlier arm); give another OUT_DIR" >&2
    exit 2
  fi
  for kv in ${arm#*=}; do sets+=(--set "$kv"); done
  unilegs-train teacher --robot a1 --preset cpu --terrain flat --iterations 100000 --seed 0 \
    --max-minutes "$minutes" --out "$out/$name" "${sets[@]}" 2>&1 | tee "$out/$name.log"
  names+=("$name") logs+=("$out/$name.log")
done
python benchmarks/curve_vs_minutes.py "${logs[@]}" --labels "${names[@]}" --plot "$out/tracking_vs_minutes.png"
