"""``unilegs.training`` (source folder ``training/``): the vectorised MuJoCo env, rewards, terrain, randomisation,
PPO teachers, evaluation, students and distillation. Imports ``unilegs`` only; never ``unilegs.export``."""

import os

# torch (OpenMP) and MuJoCo's threads take turns on the same cores. libgomp's default spin (300,000 rounds after
# each op) takes the cores from MuJoCo; PASSIVE alone (no spin) makes every small torch op pay a futex wake-up.
# PASSIVE with a short spin does neither. OpenMP reads this once, when torch loads: import ``unilegs.training``
# first, as every ``unilegs-*`` command does. A user's OMP_WAIT_POLICY leaves both alone;
# a user's GOMP_SPINCOUNT is kept (PASSIVE is still added, which changes only the spin of oversubscribed threads).
OPENMP_SPINCOUNT = 3000
if "OMP_WAIT_POLICY" not in os.environ:
    os.environ["OMP_WAIT_POLICY"] = "PASSIVE"
    os.environ.setdefault("GOMP_SPINCOUNT", str(OPENMP_SPINCOUNT))
