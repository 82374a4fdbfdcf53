#!/bin/bash
# after the a1-agile teacher: its runtime rollouts at damping 0.1 / 2, then one DAgger round of the shipped student
# over the family teachers with A1's labels from a1-agile, then the candidate's rollouts
set -uo pipefail
out=runs/s9; : "${MENAGERIE_ROOT:?set MENAGERIE_ROOT (the session ran the Menagerie rollout again by hand with it set)}"
while pgrep -f "robust_teacher.sh a1" >/dev/null; do sleep 20; done  # a1_agile_teacher.sh first
echo "== $(date -u +%T) teacher rollouts" | tee -a $out/steps.log
ck=$(ls models/teachers/a1-agile/model_*.pt)
unilegs-export --teacher $ck -o $out/a1agile.onnx
for d in 0.1 2.0; do
  python benchmarks/runtime_rollout.py $out/a1agile.onnx --robot a1 --seconds 10 --joint-damping $d --cmd 1.0,0,0 --cmd 0,0.3,0 --cmd 0,0,0.8 > $out/a1agile_rollout_d$d.txt 2>&1
done
echo "== $(date -u +%T) dagger" | tee -a $out/steps.log
unilegs-train student --kind transformer --data runs/distill9/data --init models/students/transformer_dagger.pt --dagger --dagger-rounds 1 --dagger-epochs 3 --dagger-envs 256 --seed 31 \
  --teacher a1=$ck --teacher aliengo=models/teachers/aliengo-family/model_2325.pt --teacher anymal=models/teachers/anymal-family/model_2022.pt --teacher hexapod=models/teachers/hexapod-family/model_3203.pt --teacher octopod=models/teachers/octopod-family/model_2450.pt \
  --out $out/tf_agile.pt > $out/tf_agile.log 2>&1
echo "== $(date -u +%T) rollouts" | tee -a $out/steps.log
bash benchmarks/results/session9_agile/go2_rollouts.sh $out/tf_agile.pt $out/student_agile.onnx $out/rollout_
echo "== $(date -u +%T) done" | tee -a $out/steps.log
