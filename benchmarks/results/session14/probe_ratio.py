"""Session 14: achieved / commanded vx, vy, wz of teacher checkpoints at their nominal damping and at 2.0
(``calibration.command_ratios``).   usage: python probe_ratio.py CHECKPOINT.pt ..."""

import sys

import numpy as np

from unilegs.training.calibration import command_ratios
from unilegs.training.distill import load_labeller
from unilegs.training.presets import env_config_of

for ck in sys.argv[1:]:
    desc, act, cfg = load_labeller(ck)
    nominal = float(np.mean([j.damping for j in desc.joints]))
    r = command_ratios(desc, act, env_config_of(cfg), np.array([nominal, 2.0]))
    print(ck, "nominal", nominal, "ratios vx vy wz at nominal", np.round(r[0], 3), "at 2.0", np.round(r[1], 3))
