"""Session 13: a run's curriculum levels (terrain/*) and terminations from its TensorBoard events, 7 points each.

python benchmarks/results/session13/tb_levels.py runs/s13/hex_probe
"""

import sys

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

events = EventAccumulator(sys.argv[1], size_guidance={"scalars": 0})
events.Reload()
for tag in [t for t in events.Tags()["scalars"] if t.startswith("terrain/") or "termination" in t]:
    v = events.Scalars(tag)
    points = [v[i] for i in range(0, len(v), max(1, len(v) // 6))] + [v[-1]]
    print(f"{tag:28s}", " ".join(f"{p.step}:{p.value:.2f}" for p in points))
