#!/bin/bash
# Candidate: the shipped student (session 9) + one DAgger round with the session-9 teacher set, A1's teacher swapped
# for a1-yaw; a fresh collection with that set; then the Go2 rollouts (builtin, Menagerie, builtin at damping 2).
set -uo pipefail
source benchmarks/results/session10_yaw/teachers.sh
T=(--teacher "a1=$yaw" "${T4[@]}")
echo "== $(date -u +%T) collect (shipped set, a1-yaw)" | tee -a $out/steps.log
unilegs-train collect --preset cpu --out $out/data_yaw "${T[@]}" > $out/collect_yaw.log 2>&1
dagger_round transformer $out/data_yaw models/students/transformer_dagger.pt 33 $out/tf_yaw.pt $out/student_yaw.onnx \
  $out/rollout_yaw_ "${T[@]}"
