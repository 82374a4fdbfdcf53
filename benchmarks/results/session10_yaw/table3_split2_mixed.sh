#!/bin/bash
# Table III on medium mixed of candidate 3 (tf_split2) beside the shipped Transformer, normalised as session 9's table
set -uo pipefail
out=runs/s10; export MENAGERIE_ROOT=/work/shared/menagerie
echo "== $(date -u +%T) table3 mixed medium (split2, shipped)" | tee -a $out/steps.log
unilegs-eval student --students $out/tf_split2.pt models/students/transformer_dagger.pt --teachers $out/no_teachers \
  --teacher a1=models/teachers/a1-agile/model_1216.pt --teacher aliengo=models/teachers/aliengo/model_1399.pt \
  --teacher anymal=models/teachers/anymal-robust/model_2921.pt --teacher hexapod=models/teachers/hexapod/model_799.pt \
  --teacher octopod=models/teachers/octopod/model_799.pt --teacher go2=models/teachers/go2-robust/model_2308.pt \
  --terrain mixed --difficulty medium --episodes 2 --held-out --model menagerie --out $out/table3_split2_mixed > $out/table3_split2_mixed.log 2>&1
echo "== $(date -u +%T) done table3 mixed" | tee -a $out/steps.log
