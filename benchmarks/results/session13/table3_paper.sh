#!/bin/bash
# Session 13: session 12's 64-episode Table III of the shipped students, scored with the paper's Table II reward
# alone (--reward paper: the CPU-scale extras feet_air_time, swing_height, stand_still weigh 0).
#   usage: bash table3_paper.sh TERRAIN OUT_PREFIX      (TERRAIN flat | mixed, medium)
set -euo pipefail
source benchmarks/results/session10_yaw/teachers.sh
EPISODES=8 table3 "$1" "$2" models/students/transformer_dagger.pt models/students/mlp_dagger.pt --reward paper
