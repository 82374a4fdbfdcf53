#!/bin/bash
# The a1-agile teacher (session 9): a1-family fine-tuned 45 more minutes of training time with a sharper tracking
# kernel (exp(-10 err^2) instead of exp(-4 err^2)) and joint damping drawn uniformly from 0.1-2.5 N m s/rad (was
# log-uniform), across A1's family; packed to models/teachers/a1-agile and evaluated by the script's four evaluations.
bash scripts/robust_teacher.sh a1 models/teachers/a1-family/model_3108.pt 45 a1-agile --set family.enabled=true \
  --set rewards.tracking_coef=10 --set randomization.joint_damping.distribution=uniform
