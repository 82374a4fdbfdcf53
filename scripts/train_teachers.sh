#!/usr/bin/env bash
# Train teachers one after another (one CPU-heavy job at a time on a 2-core machine), logging each run.
# usage: bash training/queue.sh ITERATIONS robot [robot ...]
set -u
iters=$1; shift
for robot in "$@"; do
  echo "=== $robot $(date -u +%FT%TZ)"
  unilegs-train teacher --robot "$robot" --preset cpu --iterations "$iters" --out "runs/teacher/$robot-cpu" \
    > "runs/teacher/$robot-cpu.log" 2>&1
  echo "=== $robot done rc=$? $(date -u +%FT%TZ)"
done
