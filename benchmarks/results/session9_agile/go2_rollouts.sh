#!/bin/bash
# A student candidate's Go2 checks: export it, then the runtime rollouts on the builtin Go2, Menagerie's Go2 and the
# builtin Go2 at joint damping 2 (lockstep, 10 s of WALK each).
# usage: bash go2_rollouts.sh STUDENT.pt ONNX OUT_PREFIX   -> OUT_PREFIX{builtin,menagerie,builtin_d2}.txt
set -uo pipefail
student=$1 onnx=$2 prefix=$3
unilegs-export "$student" -o "$onnx" --robot go2
for m in builtin menagerie; do
  python benchmarks/runtime_rollout.py "$onnx" --seconds 10 --model $m --cmd 0.5,0,0 --cmd 1.0,0,0 --cmd 0,0.3,0 \
    --cmd 0,0,0.8 --cmd 0,0,0 > "${prefix}$m.txt" 2>&1
done
python benchmarks/runtime_rollout.py "$onnx" --seconds 10 --joint-damping 2 --cmd 1.0,0,0 --cmd 0,0.3,0 --cmd 0,0,0.8 \
  > "${prefix}builtin_d2.txt" 2>&1
