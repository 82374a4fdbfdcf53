#!/bin/bash
# The a1-yaw teacher (session 10): a1-agile fine-tuned 35 more minutes with the yaw-rate tracking term's weight
# doubled (rewards.scales.ang_vel_tracking 0.5 -> 1.0), the rest of a1-agile's recipe kept (tracking kernel
# exp(-10 err^2), joint damping uniform over 0.1-2.5, across A1's family); packed to models/teachers/a1-yaw and
# evaluated by the script's four evaluations, then scored through the runtime on A1 at joint damping 0.1 and 2.
set -uo pipefail
export MENAGERIE_ROOT=/work/shared/menagerie
bash scripts/robust_teacher.sh a1 models/teachers/a1-agile/model_1216.pt 35 a1-yaw --set family.enabled=true \
  --set rewards.tracking_coef=10 --set randomization.joint_damping.distribution=uniform \
  --set rewards.scales.ang_vel_tracking=1.0
ckpt=$(ls models/teachers/a1-yaw/model_*.pt)
unilegs-export "$ckpt" --teacher --robot a1 -o runs/s10/teacher_a1_yaw.onnx
for d in 0.1 2; do
  python benchmarks/runtime_rollout.py runs/s10/teacher_a1_yaw.onnx --robot a1 --joint-damping $d --seconds 10 \
    --cmd 1.0,0,0 --cmd 0,0.3,0 --cmd 0,0,0.8 > benchmarks/results/session10_yaw/a1_yaw_rollout_d$d.txt 2>&1
done
