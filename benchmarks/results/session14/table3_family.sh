#!/bin/bash
# Session 14 probe: Table III (64 episodes a row) of dagger_family_calibrated.sh's Transformer, each row normalised by
# the teacher that labelled it (hexapod-family, octopod-family for those two rows), flat and medium mixed.
set -uo pipefail
export MENAGERIE_ROOT=/work/shared/menagerie
for terrain in flat mixed; do
  unilegs-eval student --students runs/s14/tf_cal_family.pt --teachers runs/s10/no_teachers \
    --teacher a1=models/teachers/a1-agile/model_1216.pt --teacher aliengo=models/teachers/aliengo/model_1399.pt \
    --teacher anymal=models/teachers/anymal-robust/model_2921.pt --teacher hexapod=models/teachers/hexapod-family/model_3203.pt \
    --teacher octopod=models/teachers/octopod-family/model_2450.pt --teacher go2=models/teachers/go2-robust/model_2308.pt \
    --terrain $terrain --difficulty medium --episodes 8 --held-out --model menagerie \
    --out runs/s14/table3_family_$terrain > runs/s14/table3_family_$terrain.log 2>&1
done
