#!/bin/bash
# Table III of candidate 3 (tf_split2) beside the shipped Transformer, normalised as session 9's table (A1 and its
# held-out variants by a1-agile).   usage: bash table3_split2.sh flat|mixed   (mixed: at medium difficulty)
set -uo pipefail
source benchmarks/results/session10_yaw/teachers.sh
terrain=${1:?flat or mixed}
echo "== $(date -u +%T) table3 $terrain (split2, shipped)" | tee -a $out/steps.log
table3 $terrain $out/table3_split2_$terrain $out/tf_split2.pt models/students/transformer_dagger.pt
echo "== $(date -u +%T) done table3 $terrain" | tee -a $out/steps.log
