"""Does a Table III JSON meet the transfer issue's student targets? Prints each row's Transformer / MLP and what misses.
python gate.py TABLE.json TF_NAME MLP_NAME      exit 0: the Transformer is above the MLP on every row (training
robots, the held-out average, Go2 builtin and Menagerie), >= 0.95 on the training robots, >= 0.85 on the rest"""

import json
import sys

import numpy as np

from unilegs.training.distill import TRAIN_ROBOTS

path, tf, mlp = sys.argv[1:4]
t = json.load(open(path))
held = sorted(k for k in t if "#held_out" in k)
rows = {r: [r] for r in TRAIN_ROBOTS} | {"held-out average": held, "go2": ["go2"], "go2@menagerie": ["go2@menagerie"]}
missed = []
for name, keys in rows.items():
    a, b = (float(np.mean([t[k][s] for k in keys])) for s in (tf, mlp))
    floor = 0.95 if name in TRAIN_ROBOTS else 0.85
    why = [w for w, bad in ((f"below the MLP by {b - a:.4f}", a <= b), (f"under {floor}", a < floor)) if bad]
    print(f"{name:18s} {a:.4f} / {b:.4f}  {'; '.join(why)}")
    missed += [f"{name}: {w}" for w in why]
print(f"{len(missed)} missed" + (": " + ", ".join(missed) if missed else ""))
sys.exit(1 if missed else 0)
