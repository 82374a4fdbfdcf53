#!/bin/bash
# the MLP through the same DAgger round, then Table III (flat, medium mixed) of both candidates
set -uo pipefail
out=runs/s9; export MENAGERIE_ROOT=/work/shared/menagerie
T=(--teacher a1=models/teachers/a1-agile/model_1216.pt --teacher aliengo=models/teachers/aliengo/model_1399.pt --teacher anymal=models/teachers/anymal-robust/model_2921.pt --teacher hexapod=models/teachers/hexapod/model_799.pt --teacher octopod=models/teachers/octopod/model_799.pt)
echo "== $(date -u +%T) mlp dagger" | tee -a $out/steps.log
unilegs-train student --kind mlp --data $out/data_shipped_agile --init models/students/mlp_dagger.pt --dagger --dagger-rounds 1 --dagger-epochs 3 --dagger-envs 256 --seed 32 \
  "${T[@]}" --out $out/mlp_agile2.pt > $out/mlp_agile2.log 2>&1
for terrain in flat mixed; do
  echo "== $(date -u +%T) table3 $terrain" | tee -a $out/steps.log
  unilegs-eval student --students $out/tf_agile2.pt $out/mlp_agile2.pt "${T[@]}" --teacher go2=models/teachers/go2-robust/model_2308.pt \
    --terrain $terrain --difficulty medium --episodes 2 --held-out --model menagerie --out $out/table3_$terrain > $out/table3_$terrain.log 2>&1
done
echo "== $(date -u +%T) done 3" | tee -a $out/steps.log
