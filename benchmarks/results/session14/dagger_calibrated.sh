#!/bin/bash
# Session 14: one DAgger round from each shipped student with the teachers' commands calibrated across joint damping
# (--calibrate-commands nominal, training/calibration.py): the shipped student's own teacher set (session 9), a new
# collection with the same calibration, 3 epochs over it plus the round's pairs, then the Go2 rollouts.
#   usage: bash dagger_calibrated.sh transformer|mlp [REFERENCE|none|a1cmd]
#   none: the control, the same round uncalibrated; a1cmd: A1's teacher aimed at the command, the others at nominal
set -uo pipefail
source benchmarks/results/session10_yaw/teachers.sh
out=runs/s14
kind=${1:-transformer} ref=${2:-nominal}
cal=(--calibrate-commands $ref)
[ "$ref" = none ] && cal=()
[ "$ref" = a1cmd ] && cal=(--calibrate-commands nominal --calibrate-commands a1=command)
T=(--teachers runs/s10/no_teachers --teacher a1=models/teachers/a1-agile/model_1216.pt
   --teacher aliengo=models/teachers/aliengo/model_1399.pt --teacher anymal=models/teachers/anymal-robust/model_2921.pt
   --teacher hexapod=models/teachers/hexapod/model_799.pt --teacher octopod=models/teachers/octopod/model_799.pt)
data=$out/data_cal_$ref
if [ ! -f $data/octopod.npz ]; then
  echo "== $(date -u +%T) collect (calibrated, $ref)" | tee -a $out/steps.log
  unilegs-train collect --preset cpu --out $data "${T[@]}" "${cal[@]}" > $out/collect_cal_$ref.log 2>&1
fi
if [ "$kind" = transformer ]; then init=models/students/transformer_dagger.pt name=tf_cal_$ref
else init=models/students/mlp_dagger.pt name=mlp_cal_$ref; fi
dagger_round $kind $data $init 52 $out/$name.pt $out/student_$name.onnx $out/rollout_${name}_ \
  "${T[@]}" "${cal[@]}"
