"""``unilegs.training`` (source folder ``training/``): the vectorised MuJoCo env, rewards, terrain, randomisation,
PPO teachers, evaluation, students and distillation. Imports ``unilegs`` only; never ``unilegs.export``."""

import os

# Training runs torch (OpenMP) and MuJoCo's batch threads by turns on the same cores. With the default wait policy
# torch's OpenMP workers keep spinning after every small op of the rollout (the policy's act) and take the cores from
# MuJoCo's threads; PASSIVE lets them sleep. OpenMP reads this once, when torch loads: it acts only if
# ``unilegs.training`` is imported before torch (as every ``unilegs-*`` command does); an explicit setting wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
