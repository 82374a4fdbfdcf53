"""``unilegs.training`` (source folder ``training/``): the vectorised MuJoCo env, rewards, terrain, randomisation,
PPO teachers, evaluation, students and distillation. Imports ``unilegs`` only; never ``unilegs.export``."""

import os

# Training runs torch (OpenMP) and MuJoCo's batch threads by turns on the same cores. With the default wait policy
# torch's OpenMP workers spin for ~300,000 rounds after every op and take the cores from MuJoCo's threads; with no
# spin at all (PASSIVE alone) every small op of act and of the PPO update pays a futex wake-up instead (the fused
# Adam step: 0.8 ms on 2 threads vs 0.12 ms on 1). A short spin (GNU libgomp's GOMP_SPINCOUNT) keeps a worker awake
# across one op's gap to the next, and asleep while MuJoCo steps. OpenMP reads these once, when torch loads: they act
# only if ``unilegs.training`` is imported before torch (as every ``unilegs-*`` command does); a wait policy or spin
# count the user set wins.
OPENMP_SPINCOUNT = 3000
if "OMP_WAIT_POLICY" not in os.environ:
    os.environ["OMP_WAIT_POLICY"] = "PASSIVE"
    os.environ.setdefault("GOMP_SPINCOUNT", str(OPENMP_SPINCOUNT))
