#!/bin/bash
# Session 19: one DAgger round from each shipped student (session 16's hex28 pair) whose hexapod labels come from
# the robust family teacher hexapod-family2, so that the hexapod's rollouts run in its teacher's training env: the
# mixed terrain with the curriculum, every randomisation item, the family's variants. (aliengo-family2 cannot be
# calibrated: it reaches none of its wz command at damping 2.5.) The other four teachers, the calibration and the
# collection are session 14's
# (benchmarks/results/session15/common.sh). Then the Go2 rollouts and Table III (flat and medium mixed, 64 episodes a
# row, the shipped table's normalisers).
#   usage (from the repository root): bash benchmarks/results/session19/dagger_robust.sh [EPOCHS]   -> runs/s19/{tf,mlp}_robust.pt, rollouts, runs/s19/table3_robust_*.{md,json,png,log}
set -uo pipefail
source benchmarks/results/session19/common.sh
epochs=${1:-3}
ensure_collection
for kind in transformer mlp; do
  if [ "$kind" = transformer ]; then short=tf; else short=mlp; fi
  pt=$s19/${short}_robust.pt
  echo "== $(date -u +%T) dagger ($short)" | tee -a $s19/steps.log
  unilegs-train student --kind $kind --data $data --init models/students/${kind}_dagger.pt --dagger --dagger-rounds 1 \
    --dagger-epochs "$epochs" --dagger-envs 256 --seed 59 "${R[@]}" "${cal[@]}" --out $pt > $s19/${short}_robust.log 2>&1 || { echo "$short failed: $s19/${short}_robust.log" >&2; exit 1; }
  echo "== $(date -u +%T) rollouts ($short)" | tee -a $s19/steps.log
  bash benchmarks/results/session9_agile/go2_rollouts.sh $pt $s19/student_${short}_robust.onnx $s19/rollout_${short}_robust_
done
for terrain in flat mixed; do
  echo "== $(date -u +%T) table3 $terrain" | tee -a $s19/steps.log
  EPISODES=8 table3 $terrain $s19/table3_robust_$terrain $s19/tf_robust.pt $s19/mlp_robust.pt
done
echo "== $(date -u +%T) done" | tee -a $s19/steps.log
