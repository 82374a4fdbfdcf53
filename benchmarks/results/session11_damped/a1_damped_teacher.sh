#!/bin/bash
# The a1-damped teacher (session 11): a specialist for A1's heavily damped joints. a1-yaw fine-tuned 30 more minutes
# with joint damping drawn uniformly over 1.0-2.5 N m s/rad only (a1-yaw: 0.1-2.5), the rest of its recipe kept
# (across A1's family, tracking kernel exp(-10 err^2), yaw tracking weight 1.0). Why: a1-yaw turns at 1.16x the
# command at damping 0.1 and 0.83x at 2 (0.929 / 0.662 rad/s for 0.8). Hypothesis tested: one blind policy across
# the whole range compromises its gain, so a policy of the heavy band alone turns faster there (it did not: README).
# Packed to models/teachers/a1-damped, then scored through the runtime on A1 at joint damping 1, 2 and 2.5.
set -uo pipefail
export MENAGERIE_ROOT=/work/shared/menagerie
run=runs/teacher/a1-damped out=models/teachers/a1-damped
unilegs-train teacher --robot a1 --preset cpu --iterations 100000 --max-minutes 30 \
  --init models/teachers/a1-yaw/model_961.pt --set algorithm.entropy_coef=0.001 --set family.enabled=true \
  --set rewards.tracking_coef=10 --set randomization.joint_damping.distribution=uniform \
  --set rewards.scales.ang_vel_tracking=1.0 --set "randomization.joint_damping.range=[1.0, 2.5]" \
  --out $run > $run.log 2>&1
unilegs-train pack --run $run --out $out
cp $run.log $out/train.log
ckpt=$(ls $out/model_*.pt)
unilegs-export "$ckpt" --teacher --robot a1 -o runs/s11/teacher_a1_damped.onnx
for d in 1 2 2.5; do
  python benchmarks/runtime_rollout.py runs/s11/teacher_a1_damped.onnx --robot a1 --joint-damping $d --seconds 10 \
    --cmd 1.0,0,0 --cmd 0,0.3,0 --cmd 0,0,0.8 > benchmarks/results/session11_damped/a1_damped_rollout_d$d.txt 2>&1
done
