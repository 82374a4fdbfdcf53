#!/usr/bin/env bash
# The robust-teacher recipe, stage 2: fine-tune a flat-ground teacher on the mixed terrain with every sim-to-real
# randomisation item on (the cpu preset's defaults), pack it, and evaluate it the three ways the teachers issue scores:
# flat, mixed at medium difficulty, and flat with 20 ms latency and menagerie-like joint dynamics.
# usage: bash scripts/robust_teacher.sh ROBOT FLAT_CHECKPOINT MINUTES [OUT_NAME [UNILEGS-TRAIN ARGS...]]
#   e.g. bash scripts/robust_teacher.sh go2 models/teachers/go2/model_799.pt 49      (-> models/teachers/go2-robust)
#   across the robot's morphology family (issue 11):
#        bash scripts/robust_teacher.sh a1 models/teachers/a1/model_799.pt 47 a1-family --set family.enabled=true
# Stage 1 is the flat teacher itself: unilegs-train teacher --robot R --preset cpu --terrain flat --iterations 800.
# MINUTES is the fine-tune's training-time budget; add the flat teacher's minutes for the recipe's total.
set -euo pipefail
robot=$1 flat=$2 minutes=$3 name=${4:-$1-robust}
shift $(( $# < 4 ? $# : 4 ))
extra=("$@")  # more unilegs-train teacher arguments for a new run (a resumed run keeps its config.toml)
run=runs/teacher/$name out=models/teachers/$name
mkdir -p runs/teacher
if [ -d "$run" ] && ls "$run"/model_*.pt >/dev/null 2>&1; then
  if [ ${#extra[@]} -gt 0 ]; then
    echo "robust_teacher.sh: $run exists and is resumed with its own config.toml; drop: ${extra[*]}" >&2
    exit 2
  fi
  unilegs-train teacher --robot "$robot" --resume --iterations 100000 --max-minutes "$minutes" --out "$run" \
    2>&1 | tee -a "$run.log"
else
  # entropy 0.001 (the cpu preset's 0.005 is for learning a gait from scratch): in the first two fine-tunes at 0.005
  # the action std doubled (go2 0.21 -> 0.36, a1 0.14 -> 0.29) while training tracking stayed flat
  unilegs-train teacher --robot "$robot" --preset cpu --iterations 100000 --max-minutes "$minutes" --init "$flat" \
    --set algorithm.entropy_coef=0.001 "${extra[@]}" --out "$run" 2>&1 | tee "$run.log"
fi
unilegs-train pack --run "$run" --out "$out"
cp "$run.log" "$out/train.log"
ckpt=$(ls "$out"/model_*.pt)
bash scripts/eval_teacher.sh "$robot" "$ckpt" "$out"  # flat, medium mixed, 20 ms + menagerie-like
# a teacher that trained across its morphology family: also on the family's held-out variants (flat)
if python -c "import sys; from unilegs.training.presets import read_config
sys.exit(0 if read_config(sys.argv[1]).get('family', {}).get('enabled') else 1)" "$out/config.toml"; then
  # 2 episodes per command x 8 variants: 128 episodes
  unilegs-eval teacher --robot "$robot" --checkpoint "$ckpt" --episodes 2 --held-out --json "$out/eval_held_out.json"
fi
