#!/bin/bash
# Session 15: a second calibrated DAgger round from each shipped student (session 14's), trained 6 epochs instead of
# 3 (session 14's Transformer was still improving at its third epoch, the MLP had levelled off); the same five
# teachers, the same calibration and collection as session 14, a new seed; then the Go2 rollouts.
#   usage: bash dagger_round2.sh transformer|mlp [EPOCHS]      -> runs/s15/{tf,mlp}_r2.pt, rollouts, logs
set -uo pipefail
source benchmarks/results/session10_yaw/teachers.sh
out=runs/s15
mkdir -p $out
kind=${1:-transformer} epochs=${2:-6}
cal=(--calibrate-commands nominal --calibrate-commands a1=command)
T=(--teachers runs/s10/no_teachers --teacher a1=models/teachers/a1-agile/model_1216.pt
   --teacher aliengo=models/teachers/aliengo/model_1399.pt --teacher anymal=models/teachers/anymal-robust/model_2921.pt
   --teacher hexapod=models/teachers/hexapod/model_799.pt --teacher octopod=models/teachers/octopod/model_799.pt)
data=runs/s14/data_cal_a1cmd  # session 14's collection (bash benchmarks/results/session14/dagger_calibrated.sh ... a1cmd)
if [ ! -f $data/octopod.npz ]; then
  unilegs-train collect --preset cpu --out $data "${T[@]}" "${cal[@]}" > $out/collect.log 2>&1
fi
if [ "$kind" = transformer ]; then name=tf_r2_e$epochs; else name=mlp_r2_e$epochs; fi
pt=$out/$name.pt
echo "== $(date -u +%T) dagger ($name)" | tee -a $out/steps.log
unilegs-train student --kind "$kind" --data $data --init models/students/${kind}_dagger.pt --dagger --dagger-rounds 1 \
  --dagger-epochs "$epochs" --dagger-envs 256 --seed 53 "${T[@]}" "${cal[@]}" --out $pt > $out/$name.log 2>&1
echo "== $(date -u +%T) rollouts ($name)" | tee -a $out/steps.log
bash benchmarks/results/session9_agile/go2_rollouts.sh $pt $out/student_$name.onnx $out/rollout_${name}_
echo "== $(date -u +%T) done ($name)" | tee -a $out/steps.log
