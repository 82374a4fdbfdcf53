#!/usr/bin/env bash
# Train teachers one after another (one CPU-heavy job at a time on a 2-core machine), each with a time budget,
# logging each run to runs/teacher/<robot>.log. Creates the folders it writes into.
# usage: bash scripts/train_teachers.sh MINUTES robot [robot ...]     e.g. bash scripts/train_teachers.sh 60 a1 go2
set -u
minutes=$1; shift
mkdir -p runs/teacher
for robot in "$@"; do
  echo "=== $robot $(date -u +%FT%TZ)"
  unilegs-train teacher --robot "$robot" --preset cpu --iterations 100000 --max-minutes "$minutes" \
    --out "runs/teacher/$robot" > "runs/teacher/$robot.log" 2>&1
  echo "=== $robot done rc=$? $(date -u +%FT%TZ)"
done
