#!/bin/bash
# Candidate: the shipped student (session 9) + one DAgger round with the session-9 teacher set, A1's teacher swapped
# for a1-yaw; a fresh collection with that set; then the Go2 rollouts (builtin, Menagerie, builtin at damping 2).
set -uo pipefail
source benchmarks/results/session10_yaw/teachers.sh
T=(--teacher "a1=$yaw" "${T4[@]}")
echo "== $(date -u +%T) collect (shipped set, a1-yaw)" | tee -a $out/steps.log
unilegs-train collect --preset cpu --out $out/data_yaw "${T[@]}" > $out/collect_yaw.log 2>&1
echo "== $(date -u +%T) dagger" | tee -a $out/steps.log
unilegs-train student --kind transformer --data $out/data_yaw --init models/students/transformer_dagger.pt --dagger --dagger-rounds 1 --dagger-epochs 3 --dagger-envs 256 --seed 33 \
  "${T[@]}" --out $out/tf_yaw.pt > $out/tf_yaw.log 2>&1
echo "== $(date -u +%T) rollouts" | tee -a $out/steps.log
bash benchmarks/results/session9_agile/go2_rollouts.sh $out/tf_yaw.pt $out/student_yaw.onnx $out/rollout_yaw_
echo "== $(date -u +%T) done" | tee -a $out/steps.log
