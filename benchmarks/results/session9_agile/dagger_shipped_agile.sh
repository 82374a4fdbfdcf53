#!/bin/bash
# controlled: the shipped student's own teacher set, only A1's teacher swapped for a1-agile; one DAgger round
set -uo pipefail
out=runs/s9; export MENAGERIE_ROOT=/work/shared/menagerie
T=(--teacher a1=models/teachers/a1-agile/model_1216.pt --teacher aliengo=models/teachers/aliengo/model_1399.pt --teacher anymal=models/teachers/anymal-robust/model_2921.pt --teacher hexapod=models/teachers/hexapod/model_799.pt --teacher octopod=models/teachers/octopod/model_799.pt)
echo "== $(date -u +%T) collect (shipped set, a1-agile)" | tee -a $out/steps.log
unilegs-train collect --preset cpu --out $out/data_shipped_agile "${T[@]}" > $out/collect2.log 2>&1
echo "== $(date -u +%T) dagger 2" | tee -a $out/steps.log
unilegs-train student --kind transformer --data $out/data_shipped_agile --init models/students/transformer_dagger.pt --dagger --dagger-rounds 1 --dagger-epochs 3 --dagger-envs 256 --seed 32 \
  "${T[@]}" --out $out/tf_agile2.pt > $out/tf_agile2.log 2>&1
echo "== $(date -u +%T) rollouts 2" | tee -a $out/steps.log
bash benchmarks/results/session9_agile/go2_rollouts.sh $out/tf_agile2.pt $out/student_agile2.onnx $out/rollout2_
echo "== $(date -u +%T) done 2" | tee -a $out/steps.log
