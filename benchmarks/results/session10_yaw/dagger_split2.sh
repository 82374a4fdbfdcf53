#!/bin/bash
# Candidate: a second DAgger round with A1's labels split by damping (as dagger_split.sh), from that round's student.
set -uo pipefail
out=runs/s10; export MENAGERIE_ROOT=/work/shared/menagerie
yaw=$(ls models/teachers/a1-yaw/model_*.pt)
A1=(--teacher a1=models/teachers/a1-family/model_3108.pt --damped-teacher a1=$yaw --damped-above 1.0)
T=(--teacher aliengo=models/teachers/aliengo/model_1399.pt --teacher anymal=models/teachers/anymal-robust/model_2921.pt --teacher hexapod=models/teachers/hexapod/model_799.pt --teacher octopod=models/teachers/octopod/model_799.pt)
echo "== $(date -u +%T) dagger (split, round 2)" | tee -a $out/steps.log
unilegs-train student --kind transformer --data $out/data_split --init $out/tf_split.pt --dagger --dagger-rounds 1 --dagger-epochs 3 --dagger-envs 256 --seed 35 \
  --teachers $out/no_teachers "${A1[@]}" "${T[@]}" --out $out/tf_split2.pt > $out/tf_split2.log 2>&1
echo "== $(date -u +%T) rollouts (split, round 2)" | tee -a $out/steps.log
bash benchmarks/results/session9_agile/go2_rollouts.sh $out/tf_split2.pt $out/student_split2.onnx $out/rollout_split2_
echo "== $(date -u +%T) done (split, round 2)" | tee -a $out/steps.log
