#!/bin/bash
# Session 15: a third calibrated DAgger round, from the round-2 students (dagger_round2.sh), with long rollouts:
# 32 envs x 625 steps = 12.5 s of each env per robot instead of 256 x 78 steps = 1.6 s. Why: the round-2
# Transformer falls on the hexapod at vx 1.0 after 10.8-13.9 s of walking (4 of 16 episodes,
# falltime.py), states that 1.6 s rollouts from a reset never visit. The same teachers, calibration, collection
# and epochs as round 2; then the Go2 rollouts.
#   usage: bash dagger_long.sh transformer|mlp [ENVS] [EPOCHS]   -> runs/s15/{tf,mlp}_r3_n$ENVS.pt, rollouts, logs
set -uo pipefail
source benchmarks/results/session15/common.sh
kind=${1:-transformer} envs=${2:-32} epochs=${3:-6}
if [ "$kind" = transformer ]; then short=tf; else short=mlp; fi
name=${short}_r3_n$envs pt=$out/${short}_r3_n$envs.pt
echo "== $(date -u +%T) dagger ($name)" | tee -a $out/steps.log
unilegs-train student --kind "$kind" --data $data --init $out/${short}_r2_e6.pt --dagger --dagger-rounds 1 \
  --dagger-epochs "$epochs" --dagger-envs "$envs" --seed 54 "${T[@]}" "${cal[@]}" --out $pt > $out/$name.log 2>&1
echo "== $(date -u +%T) rollouts ($name)" | tee -a $out/steps.log
bash benchmarks/results/session9_agile/go2_rollouts.sh $pt $out/student_$name.onnx $out/rollout_${name}_
echo "== $(date -u +%T) done ($name)" | tee -a $out/steps.log
