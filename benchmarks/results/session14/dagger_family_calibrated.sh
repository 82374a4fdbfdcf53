#!/bin/bash
# Session 14 probe: the calibrated round (A1 aimed at the command, the others at nominal) with the family teachers
# for the hexapod and the octopod (their flat teachers in the shipped set; aliengo-family cannot be calibrated: it
# reaches 0.026 of a strafe at damping 1.3, so Aliengo keeps its flat teacher), from the session-9 Transformer
# (git show b15cbc4:models/students/transformer_dagger.pt > runs/s14/tf_s9.pt), then the Go2 rollouts.
set -uo pipefail
source benchmarks/results/session10_yaw/teachers.sh
out=runs/s14
T=(--teachers runs/s10/no_teachers --teacher a1=models/teachers/a1-agile/model_1216.pt
   --teacher aliengo=models/teachers/aliengo/model_1399.pt --teacher anymal=models/teachers/anymal-robust/model_2921.pt
   --teacher hexapod=models/teachers/hexapod-family/model_3203.pt --teacher octopod=models/teachers/octopod-family/model_2450.pt)
cal=(--calibrate-commands nominal --calibrate-commands a1=command)
data=$out/data_cal_family
if [ ! -f $data/octopod.npz ]; then
  echo "== $(date -u +%T) collect (calibrated, family)" | tee -a $out/steps.log
  unilegs-train collect --preset cpu --out $data "${T[@]}" "${cal[@]}" > $out/collect_cal_family.log 2>&1
fi
dagger_round transformer $data $out/tf_s9.pt 52 $out/tf_cal_family.pt $out/student_tf_cal_family.onnx \
  $out/rollout_tf_cal_family_ "${T[@]}" "${cal[@]}"
