#!/bin/bash
# The MLP through the same DAgger round as dagger_split.sh (A1 split by damping), then Table III (flat, medium
# mixed) of both and of the shipped Transformer (session 9), normalised by the same teachers as session 9's table
# (A1 and its held-out variants by a1-agile).
set -uo pipefail
out=runs/s10; export MENAGERIE_ROOT=/work/shared/menagerie
yaw=$(ls models/teachers/a1-yaw/model_*.pt)
A1=(--teacher a1=models/teachers/a1-family/model_3108.pt)
T=(--teacher aliengo=models/teachers/aliengo/model_1399.pt --teacher anymal=models/teachers/anymal-robust/model_2921.pt --teacher hexapod=models/teachers/hexapod/model_799.pt --teacher octopod=models/teachers/octopod/model_799.pt)
echo "== $(date -u +%T) mlp dagger (split)" | tee -a $out/steps.log
unilegs-train student --kind mlp --data $out/data_split --init models/students/mlp_dagger.pt --dagger --dagger-rounds 1 --dagger-epochs 3 --dagger-envs 256 --seed 34 \
  --teachers $out/no_teachers "${A1[@]}" --damped-teacher a1=$yaw --damped-above 1.0 "${T[@]}" --out $out/mlp_split.pt > $out/mlp_split.log 2>&1
for terrain in flat mixed; do
  echo "== $(date -u +%T) table3 $terrain" | tee -a $out/steps.log
  unilegs-eval student --students $out/tf_split.pt $out/mlp_split.pt models/students/transformer_dagger.pt \
    --teachers $out/no_teachers --teacher a1=models/teachers/a1-agile/model_1216.pt "${T[@]}" \
    --teacher go2=models/teachers/go2-robust/model_2308.pt --terrain $terrain --difficulty medium --episodes 2 --held-out \
    --model menagerie --out $out/table3_split_$terrain > $out/table3_split_$terrain.log 2>&1
done
echo "== $(date -u +%T) done table3" | tee -a $out/steps.log
