#!/usr/bin/env bash
# Every teacher's medium mixed evaluation again (scripts/eval_teacher.sh's mixed command), on the corrected gap tiles,
# printed next to the figure committed before the fix (git show 22dd4d3:...). Overwrites each eval_mixed_medium.json.
#   usage: bash benchmarks/results/session18/reeval_mixed.sh
set -euo pipefail
cd "$(git rev-parse --show-toplevel)"
for d in models/teachers/*/; do
  n=$(basename "$d"); [ -f "$d/eval_mixed_medium.json" ] || continue
  robot=$(echo "$n" | cut -d- -f1); ckpt=$(ls "$d"/model_*.pt)
  unilegs-eval teacher --robot "$robot" --checkpoint "$ckpt" --episodes 8 --terrain mixed --difficulty medium \
    --json "$d/eval_mixed_medium.json" > /dev/null
  old="22dd4d3:models/teachers/$n/eval_mixed_medium.json"
  git cat-file -e "$old" 2>/dev/null || { echo "| $n | (trained after the fix) |"; continue; }
  git show "$old" | python -c "
import json, sys
old, new = json.load(sys.stdin), json.load(open('$d/eval_mixed_medium.json'))
cell = lambda r: f\"{r['tracking']:.4f} / {r['fall_rate']:.3f} ({round(r['fall_rate'] * r['episodes'])} of {r['episodes']})\"
tiles = ', '.join(f'\`{k}\` {v}' for k, v in new['falls_by_terrain'].items())
print(f'| $n | {cell(old)} | {cell(new)} | {tiles} |', flush=True)"
done
