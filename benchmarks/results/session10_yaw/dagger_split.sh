#!/bin/bash
# One DAgger round with A1's labels split by damping (teachers.sh: a1-yaw at leg-joint damping >= 1.0 N m s/rad,
# a1-family below; A1's rollouts run in a1-yaw's env, damping uniform over 0.1-2.5), the other four teachers as
# shipped, then the Go2 rollouts.
#   bash dagger_split.sh 1: candidate 2, from the shipped student; A1 collected anew (split), the other four's pairs
#                           copied from dagger_yaw.sh's collection (same teachers, same seed)
#   bash dagger_split.sh 2: candidate 3, a second round from candidate 2, on candidate 2's collection
set -uo pipefail
source benchmarks/results/session10_yaw/teachers.sh
round=${1:?round 1 or 2}
if [ "$round" = 1 ]; then
  init=models/students/transformer_dagger.pt name=split seed=34
  echo "== $(date -u +%T) collect a1 (split)" | tee -a $out/steps.log
  mkdir -p $out/data_split
  unilegs-train collect --preset cpu --teachers $out/no_teachers --out $out/data_split "${A1_SPLIT[@]}" > $out/collect_split.log 2>&1
  for r in aliengo anymal hexapod octopod; do cp $out/data_yaw/$r.npz $out/data_split/; done
else
  init=$out/tf_split.pt name=split2 seed=35
fi
dagger_round transformer $out/data_split $init $seed $out/tf_$name.pt $out/student_$name.onnx $out/rollout_${name}_ \
  --teachers $out/no_teachers "${A1_SPLIT[@]}" "${T4[@]}"
