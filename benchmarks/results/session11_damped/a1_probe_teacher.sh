#!/bin/bash
# Session 11's A1 teacher probes: a fine-tune with a1-agile's recipe (entropy 0.001, across A1's family, tracking
# kernel exp(-10 err^2), joint damping drawn uniformly) plus the given --set items, packed to OUT, exported, and
# scored through the runtime on A1 at each damping in DAMPINGS (rollouts: NAME_rollout_d<D>.txt in this folder).
#   usage: bash a1_probe_teacher.sh NAME INIT MINUTES OUT "DAMPINGS" [--set ITEM ...]
# As run (the README says why):
#   bash a1_probe_teacher.sh a1_damped models/teachers/a1-yaw/model_961.pt 30 models/teachers/a1-damped "1 2 2.5" \
#     --set rewards.scales.ang_vel_tracking=1.0 --set "randomization.joint_damping.range=[1.0, 2.5]"
#   bash a1_probe_teacher.sh a1_airtime models/teachers/a1-agile/model_1216.pt 25 runs/teacher/a1-airtime/packed \
#     "0.1 2" --set rewards.scales.feet_air_time=0.25
# HERE (rollouts' folder) and SCRATCH (the ONNX file's folder) default to session 11's; session 12 sets its own.
set -uo pipefail
export MENAGERIE_ROOT=/work/shared/menagerie
name=$1 init=$2 minutes=$3 out=$4 dampings=$5
shift 5
here=${HERE:-benchmarks/results/session11_damped} scratch=${SCRATCH:-runs/s11} run=runs/teacher/${name//_/-}
unilegs-train teacher --robot a1 --preset cpu --iterations 100000 --max-minutes "$minutes" --init "$init" \
  --set algorithm.entropy_coef=0.001 --set family.enabled=true --set rewards.tracking_coef=10 \
  --set randomization.joint_damping.distribution=uniform "$@" --out "$run" > "$run.log" 2>&1
unilegs-train pack --run "$run" --out "$out"
cp "$run.log" "$out/train.log"
unilegs-export "$(ls "$out"/model_*.pt)" --teacher --robot a1 -o "$scratch/teacher_$name.onnx"
for d in $dampings; do
  python benchmarks/runtime_rollout.py "$scratch/teacher_$name.onnx" --robot a1 --joint-damping "$d" --seconds 10 \
    --cmd 1.0,0,0 --cmd 0,0.3,0 --cmd 0,0,0.8 > "$here/${name}_rollout_d$d.txt" 2>&1
done
