#!/bin/bash
# Table III of candidate 3 (tf_split2) beside the shipped Transformer, normalised as session 9's table (A1 and its
# held-out variants by a1-agile).   usage: bash table3_split2.sh flat|mixed   (mixed: at medium difficulty)
set -uo pipefail
source benchmarks/results/session10_yaw/teachers.sh
terrain=${1:?flat or mixed}
echo "== $(date -u +%T) table3 $terrain (split2, shipped)" | tee -a $out/steps.log
unilegs-eval student --students $out/tf_split2.pt models/students/transformer_dagger.pt --teachers $out/no_teachers \
  --teacher a1=models/teachers/a1-agile/model_1216.pt "${T4[@]}" --teacher go2=models/teachers/go2-robust/model_2308.pt \
  --terrain $terrain --difficulty medium --episodes 2 --held-out --model menagerie --out $out/table3_split2_$terrain \
  > $out/table3_split2_$terrain.log 2>&1
echo "== $(date -u +%T) done table3 $terrain" | tee -a $out/steps.log
