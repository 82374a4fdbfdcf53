"""Session 18: a teacher on the gaps tile alone at several widths (4 episodes x 8 commands each); prints tracking, fall
rate and the per-command fall rates.

python benchmarks/results/session18/gap_sweep.py CHECKPOINT ROBOT WIDTHS     (WIDTHS: comma-separated metres)

The "before the fix" figures of gap_sweep.txt ran with commit 22dd4d3's tiles: `git show
22dd4d3:training/terrain.py > training/terrain.py`, run, then `git checkout training/terrain.py`.
"""

import sys

from unilegs.training import terrain
from unilegs.training.evaluate import evaluate_policy, load_teacher

ckpt = sys.argv[1]
desc, act, _ = load_teacher(ckpt, sys.argv[2])
for w in [float(x) for x in sys.argv[3].split(",")]:
    terrain.DIFFICULTY["medium"]["gap_width_m"] = w
    r = evaluate_policy(desc, act, terrain="gaps", episodes=4, difficulty="medium")
    print(
        f"width {w:.2f}: tracking {r['tracking']:.3f} falls {r['fall_rate']:.3f} "
        + " ".join(f"{pc['fall']:.2f}" for pc in r["per_command"]),
        flush=True,
    )
