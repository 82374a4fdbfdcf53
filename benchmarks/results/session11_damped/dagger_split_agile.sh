#!/bin/bash
# Candidate 4 (session 11): one DAgger round from the shipped student with A1's labels split by damping: a1-family
# below 1.0 N m s/rad (the light band, where the shipped student's a1-agile labels overshoot on the builtin Go2), a1-agile
# at 1.0 and above (the shipped student's own A1 teacher, so its Menagerie behaviour has the same labels); A1's
# rollouts run in a1-agile's env (damping uniform over 0.1-2.5). The other four teachers as shipped. A1's offline pairs
# are collected anew with the split; the other four's are session 10's (data_yaw: the same teachers and seed).
#   usage: bash dagger_split_agile.sh transformer|mlp
set -uo pipefail
source benchmarks/results/session10_yaw/teachers.sh
out=runs/s11
kind=${1:-transformer}
A1=(--teacher a1=models/teachers/a1-family/model_3108.pt --damped-teacher a1=models/teachers/a1-agile/model_1216.pt
    --damped-above 1.0)
if [ ! -f $out/data_split_agile/a1.npz ]; then
  echo "== $(date -u +%T) collect a1 (split a1-family / a1-agile)" | tee -a $out/steps.log
  mkdir -p $out/data_split_agile
  unilegs-train collect --preset cpu --teachers runs/s10/no_teachers --out $out/data_split_agile "${A1[@]}" \
    > $out/collect_split_agile.log 2>&1
  for r in aliengo anymal hexapod octopod; do cp runs/s10/data_yaw/$r.npz $out/data_split_agile/; done
fi
if [ "$kind" = transformer ]; then init=models/students/transformer_dagger.pt name=tf_sa
else init=models/students/mlp_dagger.pt name=mlp_sa; fi
dagger_round $kind $out/data_split_agile $init 42 $out/$name.pt $out/student_$name.onnx $out/rollout_${name}_ \
  --teachers runs/s10/no_teachers "${A1[@]}" "${T4[@]}"
