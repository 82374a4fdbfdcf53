#!/bin/bash
# Probe (session 11): does the gait reward hold A1's turning back on damped joints? a1-agile (the shipped student's
# A1 teacher) fine-tuned 25 more minutes with the feet_air_time weight 1.0 -> 0.25 (it pays (air time - 0.25 s) at
# each touchdown, i.e. for long swings, which damped joints make slow), the rest of a1-agile's recipe kept. Packed to
# runs/teacher/a1-airtime (not a teacher of the table), scored through the runtime on A1 at damping 0.1 and 2.
set -uo pipefail
export MENAGERIE_ROOT=/work/shared/menagerie
run=runs/teacher/a1-airtime
unilegs-train teacher --robot a1 --preset cpu --iterations 100000 --max-minutes 25 \
  --init models/teachers/a1-agile/model_1216.pt --set algorithm.entropy_coef=0.001 --set family.enabled=true \
  --set rewards.tracking_coef=10 --set randomization.joint_damping.distribution=uniform \
  --set rewards.scales.feet_air_time=0.25 --out $run > $run.log 2>&1
unilegs-train pack --run $run --out $run/packed
unilegs-export "$(ls $run/packed/model_*.pt)" --teacher --robot a1 -o runs/s11/teacher_a1_airtime.onnx
for d in 0.1 2; do
  python benchmarks/runtime_rollout.py runs/s11/teacher_a1_airtime.onnx --robot a1 --joint-damping $d --seconds 10 \
    --cmd 1.0,0,0 --cmd 0,0.3,0 --cmd 0,0,0.8 > benchmarks/results/session11_damped/a1_airtime_rollout_d$d.txt 2>&1
done
