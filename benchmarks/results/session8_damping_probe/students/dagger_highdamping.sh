#!/bin/bash
# One DAgger round on the shipped Transformer whose rollouts draw joint damping from 1.0-2.5 (Menagerie's Go2: 2)
set -euo pipefail
out=runs/ftd; mkdir -p $out
echo "== $(date -u +%T) start" | tee -a $out/steps.log
unilegs-train student --kind transformer --data runs/distill9/data --init models/students/transformer_dagger.pt --dagger --dagger-rounds 1 --dagger-epochs 2 --dagger-envs 256 --seed 21 \
  --teacher a1=models/teachers/a1-family/model_3108.pt --teacher aliengo=models/teachers/aliengo-family/model_2325.pt --teacher anymal=models/teachers/anymal-family/model_2022.pt --teacher hexapod=models/teachers/hexapod-family/model_3203.pt --teacher octopod=models/teachers/octopod-family/model_2450.pt \
  --dagger-set "randomization.joint_damping.range=[1.0, 2.5]" --out $out/tf_damp.pt 2>&1 | tee $out/tf.log
unilegs-export $out/tf_damp.pt -o $out/student_damp.onnx --robot go2
for m in builtin menagerie; do
  python benchmarks/runtime_rollout.py $out/student_damp.onnx --seconds 10 --model $m --cmd 0.5,0,0 --cmd 1.0,0,0 --cmd 0,0.3,0 --cmd 0,0,0.8 --cmd 0,0,0 > $out/rollout_$m.txt 2>&1
done
python benchmarks/runtime_rollout.py $out/student_damp.onnx --seconds 10 --joint-damping 2 --cmd 1.0,0,0 --cmd 0,0.3,0 --cmd 0,0,0.8 > $out/rollout_builtin_d2.txt 2>&1
echo "== $(date -u +%T) done" | tee -a $out/steps.log
