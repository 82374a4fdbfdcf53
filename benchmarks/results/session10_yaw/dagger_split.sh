#!/bin/bash
# Candidate: A1's labels by damping band. The shipped student (session 9) + one DAgger round in which A1's states at
# leg-joint damping >= 1.0 N m s/rad are labelled by a1-yaw (trained across 0.1-2.5) and the rest by a1-family
# (the session-7 student's A1 teacher, precise on lightly damped joints); A1's rollouts run in a1-yaw's env (damping
# uniform over 0.1-2.5). The other four teachers as shipped; their pairs are the same collection as dagger_yaw.sh's
# (same teachers, same seed), copied. Then the Go2 rollouts.
set -uo pipefail
out=runs/s10; export MENAGERIE_ROOT=/work/shared/menagerie
yaw=$(ls models/teachers/a1-yaw/model_*.pt)
A1=(--teacher a1=models/teachers/a1-family/model_3108.pt --damped-teacher a1=$yaw --damped-above 1.0)
T=(--teacher aliengo=models/teachers/aliengo/model_1399.pt --teacher anymal=models/teachers/anymal-robust/model_2921.pt --teacher hexapod=models/teachers/hexapod/model_799.pt --teacher octopod=models/teachers/octopod/model_799.pt)
echo "== $(date -u +%T) collect a1 (split)" | tee -a $out/steps.log
mkdir -p $out/data_split $out/no_teachers
unilegs-train collect --preset cpu --teachers $out/no_teachers --out $out/data_split "${A1[@]}" > $out/collect_split.log 2>&1
for r in aliengo anymal hexapod octopod; do cp $out/data_yaw/$r.npz $out/data_split/; done
echo "== $(date -u +%T) dagger (split)" | tee -a $out/steps.log
unilegs-train student --kind transformer --data $out/data_split --init models/students/transformer_dagger.pt --dagger --dagger-rounds 1 --dagger-epochs 3 --dagger-envs 256 --seed 34 \
  --teachers $out/no_teachers "${A1[@]}" "${T[@]}" --out $out/tf_split.pt > $out/tf_split.log 2>&1
echo "== $(date -u +%T) rollouts (split)" | tee -a $out/steps.log
bash benchmarks/results/session9_agile/go2_rollouts.sh $out/tf_split.pt $out/student_split.onnx $out/rollout_split_
echo "== $(date -u +%T) done (split)" | tee -a $out/steps.log
