#!/bin/bash
# Session 15: Table III (64 episodes a row, the shipped table's normalisers, A1's held-out variants, Menagerie's Go2)
# of a pair of session-15/16 students.   usage: bash table3.sh NAME TERRAIN...   (NAME: r2_e6, r3_n32, hexfast,
# hex12, hexlr, hex28; reads runs/s15/{tf,mlp}_NAME.pt, writes runs/s15/table3_NAME_TERRAIN.{md,json,png,log})
set -uo pipefail
source benchmarks/results/session10_yaw/teachers.sh
name=$1
shift
for terrain in "$@"; do
  echo "== $(date -u +%T) table3 $name $terrain" | tee -a runs/s15/steps.log
  EPISODES=8 table3 $terrain runs/s15/table3_${name}_$terrain runs/s15/tf_$name.pt runs/s15/mlp_$name.pt
done
echo "== $(date -u +%T) table3 done" | tee -a runs/s15/steps.log
