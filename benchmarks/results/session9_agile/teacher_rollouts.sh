#!/bin/bash
# The A1 teachers and students through the runtime on A1 at joint damping 0.1 and 2 (lockstep, 10 s of WALK each);
# run from the repository root: bash benchmarks/results/session9_agile/teacher_rollouts.sh OUT_DIR [student.pt ...]
# teacher_rollouts.txt: OUT_DIR runs/s9/tr with the session-7 student (git show 445396b:models/students/transformer_dagger.pt
# > /tmp/old_tf.pt) and the shipped one (models/students/transformer_dagger.pt)
set -euo pipefail
out=$1; shift; mkdir -p "$out"
unilegs-export --teacher models/teachers/a1-family/model_3108.pt -o "$out/a1-family.onnx"
unilegs-export --teacher models/teachers/a1-agile/model_1216.pt -o "$out/a1-agile.onnx"
pols=("$out/a1-family.onnx" "$out/a1-agile.onnx")
for s in "$@"; do n=$(basename "$s" .pt); unilegs-export "$s" --robot a1 -o "$out/${n}_a1.onnx"; pols+=("$out/${n}_a1.onnx"); done
for p in "${pols[@]}"; do
  for d in 0.1 2.0; do
    python benchmarks/runtime_rollout.py "$p" --robot a1 --seconds 10 --joint-damping $d --cmd 1.0,0,0 --cmd 0,0.3,0 --cmd 0,0,0.8
  done
done
