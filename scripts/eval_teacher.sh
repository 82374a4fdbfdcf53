#!/usr/bin/env bash
# A robust teacher's three evaluations (the teachers issue's targets), 64 episodes each (8 commands x 8 seeded
# starts: a fall rate near the 10 % target cannot be told from 16), into
# OUT/eval_{flat,mixed_medium,lat20_menagerie}.json, and one summary line (tracking / fall rate).
#   usage: bash scripts/eval_teacher.sh ROBOT CHECKPOINT OUT
#   all committed robust and family teachers (their folder names start with the robot's):
#     for d in models/teachers/*/; do [ -f "$d/eval_mixed_medium.json" ] && bash scripts/eval_teacher.sh \
#       "$(basename "$d" | cut -d- -f1)" "$(ls "$d"/model_*.pt)" "$d"; done
set -euo pipefail
robot=$1 ckpt=$2 out=$3
ev=(unilegs-eval teacher --robot "$robot" --checkpoint "$ckpt" --episodes 8)
"${ev[@]}" --json "$out/eval_flat.json" > /dev/null
"${ev[@]}" --terrain mixed --difficulty medium --json "$out/eval_mixed_medium.json" > /dev/null
"${ev[@]}" --latency-ms 20 --dynamics menagerie-like --json "$out/eval_lat20_menagerie.json" > /dev/null
python - "$out" "$ckpt" <<'PY'
import json, sys
out, ckpt = sys.argv[1:]
cells = []
for kind in ("flat", "mixed_medium", "lat20_menagerie"):
    r = json.load(open(f"{out}/eval_{kind}.json"))
    cells.append(f"{r['tracking']:.3f} / {r['fall_rate']:.3f} ({round(r['fall_rate'] * r['episodes'])} of {r['episodes']})")
print(f"| {ckpt} | " + " | ".join(cells) + " |")
PY
