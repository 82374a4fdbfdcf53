#!/usr/bin/env bash
# Session 18: the shipped students' Table III on medium mixed again, on the corrected gap tiles, with session 15's
# normalisers and rows (64 episodes a row, A1's held-out variants, Menagerie's Go2).
#   usage: bash benchmarks/results/session18/table3_mixed.sh   (-> models/students/table3_mixed.{md,json,png,log})
set -euo pipefail
cd "$(git rev-parse --show-toplevel)"
source benchmarks/results/session10_yaw/teachers.sh
EPISODES=8 table3 mixed models/students/table3_mixed models/students/transformer_dagger.pt models/students/mlp_dagger.pt
