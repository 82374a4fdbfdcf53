#!/bin/bash
# Probe: does a Go2 teacher fine-tuned with joint damping drawn uniformly (42 % of envs above 1.5 N m s/rad; log-uniform:
# 16 %) strafe and turn better on Menagerie's Go2 (damping 2)? B is the control: the same minutes, log-uniform.
set -uo pipefail
for arm in A:uniform B:log_uniform; do
  name=${arm%%:*} dist=${arm#*:}
  out=runs/probe_$name
  echo "== $(date -u +%T) arm $name ($dist)" | tee -a runs/probe_steps.log
  unilegs-train teacher --robot go2 --preset cpu --iterations 100000 --max-minutes 17 \
    --init models/teachers/go2-robust/model_2308.pt --set algorithm.entropy_coef=0.001 \
    --set "randomization.joint_damping.distribution=\"$dist\"" --out $out > $out.log 2>&1
  ck=$(ls $out/model_*.pt | sort -V | tail -1)
  for m in menagerie builtin; do
    unilegs-eval teacher --robot go2 --checkpoint $ck --episodes 1 --model $m --json $out/eval_$m.json > $out/eval_$m.txt 2>&1
  done
done
echo "== $(date -u +%T) done" | tee -a runs/probe_steps.log
