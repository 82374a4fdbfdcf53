#!/bin/bash
# Session 19, second try: dagger_robust.sh's round kept the collection's hexapod pairs from the flat hexapod teacher
# (40k against the round's 20k from hexapod-family2, so the two teachers' labels fought: the students' hexapod val
# mse 0.011 / 0.027 against 0.001-0.002 on the other robots). Here the collection itself is re-made with
# dagger_robust.sh's teachers (hexapod-family2 for the hexapod, session 14's for the rest; same calibration), then one
# DAgger round from each shipped student on it, the Go2 rollouts and Table III (flat and medium mixed).
#   usage (from the repository root): bash benchmarks/results/session19/dagger_robust2.sh [EPOCHS]   -> runs/s19/data_robust, runs/s19/{tf,mlp}_robust2.pt, rollouts, tables
#   FROM=robust2 TAG=robust3 SEED=61 bash benchmarks/results/session19/dagger_robust2.sh: the next round, from runs/s19/{tf,mlp}_robust2.pt
set -uo pipefail
source benchmarks/results/session19/common.sh
epochs=${1:-3} tag=${TAG:-robust2} seed=${SEED:-59}
data19=runs/s19/data_robust
if [ ! -f $data19/octopod.npz ]; then
  echo "== $(date -u +%T) collect" | tee -a $s19/steps.log
  unilegs-train collect --preset cpu --out $data19 "${R[@]}" "${cal[@]}" > $s19/collect_robust.log 2>&1 || { echo "collect failed: $s19/collect_robust.log" >&2; exit 1; }
fi
for kind in transformer mlp; do
  if [ "$kind" = transformer ]; then short=tf; else short=mlp; fi
  pt=$s19/${short}_$tag.pt init=models/students/${kind}_dagger.pt
  if [ -n "${FROM:-}" ]; then init=$s19/${short}_$FROM.pt; fi
  echo "== $(date -u +%T) dagger ($short)" | tee -a $s19/steps.log
  unilegs-train student --kind $kind --data $data19 --init $init --dagger --dagger-rounds 1 \
    --dagger-epochs "$epochs" --dagger-envs 256 --seed $seed "${R[@]}" "${cal[@]}" --out $pt > $s19/${short}_$tag.log 2>&1 || { echo "$short failed: $s19/${short}_$tag.log" >&2; exit 1; }
  echo "== $(date -u +%T) rollouts ($short)" | tee -a $s19/steps.log
  bash benchmarks/results/session9_agile/go2_rollouts.sh $pt $s19/student_${short}_$tag.onnx $s19/rollout_${short}_${tag}_
done
for terrain in flat mixed; do
  echo "== $(date -u +%T) table3 $terrain" | tee -a $s19/steps.log
  EPISODES=8 table3 $terrain $s19/table3_${tag}_$terrain $s19/tf_$tag.pt $s19/mlp_$tag.pt
done
echo "== $(date -u +%T) done" | tee -a $s19/steps.log
