#!/bin/bash
# Session 14: Table III (64 episodes a row, the shipped table's normalisers, A1's held-out variants, Menagerie's Go2)
# of the calibrated students, flat and medium mixed.   usage: bash table3_cal.sh [REFERENCE]
set -uo pipefail
source benchmarks/results/session10_yaw/teachers.sh
ref=${1:-nominal}
for terrain in flat mixed; do
  echo "== $(date -u +%T) table3 $terrain" | tee -a runs/s14/steps.log
  EPISODES=8 table3 $terrain runs/s14/table3_cal_${ref}_$terrain runs/s14/tf_cal_$ref.pt runs/s14/mlp_cal_$ref.pt
done
echo "== $(date -u +%T) table3 done" | tee -a runs/s14/steps.log
