#!/bin/bash
# Table III of one of candidate 4's students (dagger_split_agile.sh), normalised as the shipped table
# (session 9: A1 and its held-out variants by a1-agile, Go2 by go2-robust), same seeds, commands and terrains.
#   usage: bash table3_sa.sh flat|mixed [tf_sa|mlp_sa]   (mixed: at medium difficulty; default tf_sa)
set -uo pipefail
source benchmarks/results/session10_yaw/teachers.sh
out=runs/s11
terrain=${1:?flat or mixed} student=${2:-tf_sa}
echo "== $(date -u +%T) table3 $terrain ($student)" | tee -a $out/steps.log
table3 $terrain $out/table3_${student}_$terrain $out/$student.pt
echo "== $(date -u +%T) done table3 $terrain" | tee -a $out/steps.log
