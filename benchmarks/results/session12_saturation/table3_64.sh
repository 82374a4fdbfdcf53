#!/bin/bash
# Session 12: Table III of the shipped students (Transformer and MLP) with 8 episodes per command (64 a row), on
# TERRAIN (flat | mixed, medium), beside the shipped table's normalisers (A1 by a1-agile, Go2 by go2-robust), with
# A1's held-out variants and Menagerie's Go2.   usage: bash table3_64.sh TERRAIN OUT_PREFIX
set -euo pipefail
export MENAGERIE_ROOT=${MENAGERIE_ROOT:-../shared/menagerie}
terrain=$1 out=$2
mkdir -p "$(dirname "$out")/no_teachers"  # an empty --teachers folder: only the teachers named here
unilegs-eval student --students models/students/transformer_dagger.pt models/students/mlp_dagger.pt \
  --teachers "$(dirname "$out")/no_teachers" --teacher a1=models/teachers/a1-agile/model_1216.pt \
  --teacher aliengo=models/teachers/aliengo/model_1399.pt --teacher anymal=models/teachers/anymal-robust/model_2921.pt \
  --teacher hexapod=models/teachers/hexapod/model_799.pt --teacher octopod=models/teachers/octopod/model_799.pt \
  --teacher go2=models/teachers/go2-robust/model_2308.pt --terrain "$terrain" --difficulty medium --episodes 8 \
  --held-out --model menagerie --out "$out" > "$out.log" 2>&1
