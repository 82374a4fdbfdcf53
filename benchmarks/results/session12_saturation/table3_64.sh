#!/bin/bash
# Session 12: Table III of the shipped students (Transformer and MLP) with 8 episodes per command (64 a row), on
# TERRAIN (flat | mixed, medium): session 10's table3 (the shipped table's normalisers, A1's held-out variants,
# Menagerie's Go2).   usage: bash table3_64.sh TERRAIN OUT_PREFIX
set -euo pipefail
source benchmarks/results/session10_yaw/teachers.sh
EPISODES=8 table3 "$1" "$2" models/students/transformer_dagger.pt models/students/mlp_dagger.pt
