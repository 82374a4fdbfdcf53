#!/usr/bin/env bash
# The distillation stage, top to bottom: collect (observation, teacher action) pairs from every training teacher,
# distil a Transformer and an MLP student offline, refine each by three DAgger rounds, score them (Table III on flat
# and on medium mixed terrain, with Menagerie's Go2 and, for family-trained teachers, the held-out variants), export
# the DAgger Transformer for Go2 and drive it through the runtime on the builtin and the Menagerie Go2.
# usage: bash scripts/distill_students.sh OUT_DIR ROBOT=TEACHER.pt ...   (one per training robot, plus go2=...)
#   e.g. bash scripts/distill_students.sh runs/distill7 a1=models/teachers/a1-family/model_N.pt ... \
#          go2=models/teachers/go2-robust/model_2308.pt
# Needs MENAGERIE_ROOT for the Menagerie rows (skipped without it). Wall time on the 2-core box: 107 minutes for the
# shipped students (step times in models/students/distill_steps.log), 93 of them the Transformer's.
set -euo pipefail
out=${1:?usage: distill_students.sh OUT_DIR ROBOT=TEACHER.pt ...}
shift
train=() all=()  # the training robots' teachers (collect, DAgger) and all of them, the test robot's too (Table III)
for t in "$@"; do
  all+=(--teacher "$t")
  [ "${t%%=*}" = go2 ] || train+=(--teacher "$t")  # the test robot is never distilled
done
mkdir -p "$out"
log() { echo "== $(date -u +%H:%M:%S) $*" | tee -a "$out/steps.log"; }

log collect
unilegs-train collect --preset cpu --out "$out/data" "${train[@]}" 2>&1 | tee "$out/collect.log"
for kind in mlp transformer; do
  epochs=$([ "$kind" = transformer ] && echo 20 || echo 12)
  log "$kind offline, $epochs epochs"
  unilegs-train student --kind "$kind" --data "$out/data" --epochs "$epochs" --out "$out/$kind.pt" \
    2>&1 | tee "$out/$kind.log"
  prev=$out/$kind.pt
  for round in 1 2 3; do
    log "$kind DAgger round $round"
    envs=$([ "$round" = 1 ] && echo 64 || echo 256)
    next=$out/${kind}_r$round.pt
    [ "$round" = 3 ] && next=$out/${kind}_dagger.pt
    unilegs-train student --kind "$kind" --data "$out/data" --init "$prev" --dagger --dagger-epochs 10 \
      --dagger-envs "$envs" --seed $((round - 1)) "${train[@]}" --out "$next" 2>&1 | tee -a "$out/${kind}_dagger.log"
    prev=$next
  done
done

students=("$out"/{transformer_dagger,mlp_dagger}.pt)  # the two that ship; each table row runs the teacher too
rows=()
# held-out variants of every family-trained teacher (unilegs-eval refuses when none trained on a family)
for t in "$@"; do
  config="$(dirname "${t#*=}")/config.toml"
  if python -c "import sys; from unilegs.training.presets import read_config
sys.exit(0 if read_config(sys.argv[1]).get('family', {}).get('enabled') else 1)" "$config" 2>/dev/null; then
    rows=(--held-out)
  fi
done
[ -n "${MENAGERIE_ROOT:-}" ] && rows+=(--model menagerie)
for terrain in flat mixed; do
  log "Table III, $terrain"
  unilegs-eval student --students "${students[@]}" "${all[@]}" --terrain "$terrain" --difficulty medium \
    --episodes 2 "${rows[@]}" --out "$out/table3_$terrain" 2>&1 | tee "$out/table3_$terrain.log"
done

log export
unilegs-export "$out/transformer_dagger.pt" -o "$out/student_go2.onnx" --robot go2
for model in builtin ${MENAGERIE_ROOT:+menagerie}; do
  log "runtime rollout, $model Go2"
  python benchmarks/runtime_rollout.py "$out/student_go2.onnx" --seconds 10 --model "$model" \
    --cmd 0.5,0,0 --cmd 1.0,0,0 --cmd 0,0.3,0 --cmd 0,0,0.8 --cmd 0,0,0 2>&1 | tee "$out/rollout_$model.txt"
done
log done
