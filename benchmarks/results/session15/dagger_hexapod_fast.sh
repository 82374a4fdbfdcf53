#!/bin/bash
# Session 15-16: a DAgger round aimed at the one Table III row where the Transformer trails the MLP: the hexapod at
# vx 1.0, where session 14's Transformer falls in 4 of 16 flat episodes (falltime.py) and the MLP in none. From each
# student (session 14's, or INIT below), only the hexapod's teacher rolls out: 32 envs x 625 steps (12.5 s each)
# with fast forward commands (vx 0.7-1.0, |vy| <= 0.1, |wz| <= 0.3, no standing); then EPOCHS epochs over the
# collection plus those 20k pairs (the other robots' states are session 14's collection), and the Go2 rollouts.
#   usage: bash dagger_hexapod_fast.sh transformer|mlp [EPOCHS [TAG]]   -> runs/s15/{tf,mlp}_TAG.pt (default TAG
#   hexfast), rollouts, logs; LR=X in the environment passes --lr X (DAgger retrains at half of it; default the
#   preset's 1e-3); INIT=S.pt starts from S.pt instead of models/students/KIND_dagger.pt (since session 16 that
#   is hex28 itself; session 14's: git show 5d8df17:models/students/KIND_dagger.pt > S.pt)
set -uo pipefail
source benchmarks/results/session15/common.sh
kind=${1:-transformer} epochs=${2:-4} tag=${3:-hexfast}
ensure_collection
if [ "$kind" = transformer ]; then short=tf; else short=mlp; fi
name=${short}_$tag pt=$out/${short}_$tag.pt
echo "== $(date -u +%T) dagger ($name)" | tee -a $out/steps.log
unilegs-train student --kind "$kind" --data $data --init ${INIT:-models/students/${kind}_dagger.pt} \
  --dagger --dagger-rounds 1 --dagger-epochs "$epochs" --dagger-envs 32 --seed 55 \
  --teachers runs/s10/no_teachers --teacher hexapod=models/teachers/hexapod/model_799.pt \
  --dagger-set 'commands.vx=[0.7,1.0]' --dagger-set 'commands.vy=[-0.1,0.1]' --dagger-set 'commands.wz=[-0.3,0.3]' \
  --dagger-set commands.standing_prob=0.0 ${LR:+--lr $LR} --out $pt > $out/$name.log 2>&1
echo "== $(date -u +%T) rollouts ($name)" | tee -a $out/steps.log
bash benchmarks/results/session9_agile/go2_rollouts.sh $pt $out/student_$name.onnx $out/rollout_${name}_
echo "== $(date -u +%T) done ($name)" | tee -a $out/steps.log
