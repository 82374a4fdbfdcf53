#!/bin/bash
# Session 20: DAgger from session 19's r2 pair (models/students/candidates/{tf,mlp}_robust2.pt) on r2's collection
# (runs/s19/data_robust, re-made by session 19's command when missing), session 19's teachers and calibration. Both
# students get the same rounds, epochs, envs and seed. Table III flat, then medium mixed only where flat meets every
# student target (gate.py), then the Go2 rollouts only where mixed does too.
# SPLIT=1: A1's labels split by leg-joint damping, a1-family's below 1.0 N m s/rad and a1-agile's (the A1 teacher
# otherwise) above, calibrated as before, over a collection re-made with that split (runs/s20/data_split): a1-agile
# tracks forward commands on A1 at the nominal damping with lin-vel error 0.23-0.24 (a1-family 0.12-0.16).
#   usage (from the repository root): TAG=r4 ROUNDS=2 EPOCHS=3 ENVS=256 SEED=67 [SPLIT=1] bash benchmarks/results/session20/dagger_from_r2.sh
#   FROM=split1 TAG=split2 ...: from runs/s20/{tf,mlp}_split1.pt instead of r2
set -uo pipefail
source benchmarks/results/session19/common.sh
tag=${TAG:?} rounds=${ROUNDS:-1} epochs=${EPOCHS:-3} envs=${ENVS:-256} seed=${SEED:?}
s20=runs/s20 data19=runs/s19/data_robust gate=benchmarks/results/session20/gate.py
if [ "${SPLIT:-0}" = 1 ]; then
  R=("${R[@]/a1=models\/teachers\/a1-agile\/model_1216.pt/a1=models/teachers/a1-family/model_3108.pt}"
     --damped-teacher a1=models/teachers/a1-agile/model_1216.pt --damped-above 1.0)
  data19=runs/s20/data_split
fi
mkdir -p $s20
if [ ! -f $data19/octopod.npz ]; then
  echo "== $(date -u +%T) collect $data19" | tee -a $s20/steps.log
  unilegs-train collect --preset cpu --out $data19 "${R[@]}" "${cal[@]}" > $s20/collect_$(basename $data19).log 2>&1 || { echo "collect failed" >&2; exit 1; }
fi
for kind in transformer mlp; do
  if [ "$kind" = transformer ]; then short=tf; else short=mlp; fi
  init=models/students/candidates/${short}_robust2.pt
  if [ -n "${FROM:-}" ]; then init=$s20/${short}_$FROM.pt; fi
  echo "== $(date -u +%T) dagger $short $tag from $init" | tee -a $s20/steps.log
  unilegs-train student --kind $kind --data $data19 --init $init --dagger \
    --dagger-rounds "$rounds" --dagger-epochs "$epochs" --dagger-envs "$envs" --seed "$seed" "${R[@]}" "${cal[@]}" \
    --out $s20/${short}_$tag.pt > $s20/${short}_$tag.log 2>&1 || { echo "$short failed: $s20/${short}_$tag.log" >&2; exit 1; }
done
for terrain in flat mixed; do
  echo "== $(date -u +%T) table3 $terrain $tag" | tee -a $s20/steps.log
  EPISODES=8 table3 $terrain $s20/table3_${tag}_$terrain $s20/tf_$tag.pt $s20/mlp_$tag.pt || { echo "table3 failed" >&2; exit 1; }
  python $gate $s20/table3_${tag}_$terrain.json tf_$tag mlp_$tag | tee $s20/gate_${tag}_$terrain.txt
  if [ "${PIPESTATUS[0]}" != 0 ]; then echo "== $(date -u +%T) $tag misses on $terrain; stop" | tee -a $s20/steps.log; exit 0; fi
done
for short in tf mlp; do
  echo "== $(date -u +%T) rollouts $short $tag" | tee -a $s20/steps.log
  bash benchmarks/results/session9_agile/go2_rollouts.sh $s20/${short}_$tag.pt $s20/student_${short}_$tag.onnx $s20/rollout_${short}_${tag}_
done
echo "== $(date -u +%T) done $tag" | tee -a $s20/steps.log
