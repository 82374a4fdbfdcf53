#!/bin/bash
# DAgger fine-tune of the shipped Transformer with the family teachers (today's CPU trains torch ~4x slower than distill8's)
# As run in session 8; round 2 was stopped (round 1 was no better). runs/distill9/data came from the collect step of
# scripts/distill_students.sh with the five family teachers below (anymal: anymal-family).
set -euo pipefail
out=runs/ft9; mkdir -p $out
T="--teacher a1=models/teachers/a1-family/model_3108.pt --teacher aliengo=models/teachers/aliengo-family/model_2325.pt --teacher anymal=models/teachers/anymal-family/model_2022.pt --teacher hexapod=models/teachers/hexapod-family/model_3203.pt --teacher octopod=models/teachers/octopod-family/model_2450.pt"
prev=models/students/transformer_dagger.pt
for r in 1 2; do
  echo "== $(date -u +%T) round $r" | tee -a $out/steps.log
  unilegs-train student --kind transformer --data runs/distill9/data --init $prev --dagger --dagger-epochs 3 --dagger-envs 256 --seed $((r+10)) $T --out $out/tf_r$r.pt 2>&1 | tee -a $out/tf.log
  prev=$out/tf_r$r.pt
  unilegs-export $prev -o $out/student_r$r.onnx --robot go2
  for m in builtin menagerie; do
    python benchmarks/runtime_rollout.py $out/student_r$r.onnx --seconds 10 --model $m --cmd 0.5,0,0 --cmd 1.0,0,0 --cmd 0,0.3,0 --cmd 0,0,0.8 --cmd 0,0,0 > $out/rollout_r${r}_$m.txt 2>&1
  done
done
echo "== $(date -u +%T) done" | tee -a $out/steps.log
