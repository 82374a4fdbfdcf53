#!/bin/bash
# Session 15: a second calibrated DAgger round from each shipped student (session 14's), trained 6 epochs instead of
# 3 (session 14's Transformer was still improving at its third epoch, the MLP had levelled off); the same five
# teachers, the same calibration and collection as session 14, a new seed; then the Go2 rollouts.
#   usage: bash dagger_round2.sh transformer|mlp [EPOCHS]      -> runs/s15/{tf,mlp}_r2.pt, rollouts, logs
set -uo pipefail
source benchmarks/results/session15/common.sh
kind=${1:-transformer} epochs=${2:-6}
ensure_collection
if [ "$kind" = transformer ]; then name=tf_r2_e$epochs; else name=mlp_r2_e$epochs; fi
pt=$out/$name.pt
echo "== $(date -u +%T) dagger ($name)" | tee -a $out/steps.log
unilegs-train student --kind "$kind" --data $data --init models/students/${kind}_dagger.pt --dagger --dagger-rounds 1 \
  --dagger-epochs "$epochs" --dagger-envs 256 --seed 53 "${T[@]}" "${cal[@]}" --out $pt > $out/$name.log 2>&1
echo "== $(date -u +%T) rollouts ($name)" | tee -a $out/steps.log
bash benchmarks/results/session9_agile/go2_rollouts.sh $pt $out/student_$name.onnx $out/rollout_${name}_
echo "== $(date -u +%T) done ($name)" | tee -a $out/steps.log
