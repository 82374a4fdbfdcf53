"""A run's curriculum levels (TensorBoard ``terrain/level*``) as the CSV committed beside a teacher: every 25th
iteration and the last, columns ``iteration,level,level_<type>...`` (the format of session 17's files).

python benchmarks/results/session18/tb_levels_csv.py runs/teacher/NAME models/teachers/NAME/curriculum_levels.csv
"""

import csv
import sys

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

events = EventAccumulator(sys.argv[1], size_guidance={"scalars": 0})
events.Reload()
tags = sorted(t for t in events.Tags()["scalars"] if t.startswith("terrain/level"))
series = {t: {e.step: e.value for e in events.Scalars(t)} for t in tags}
steps = sorted(series["terrain/level"])
keep = [s for s in steps if s % 25 == 0] + ([steps[-1]] if steps[-1] % 25 else [])
with open(sys.argv[2], "w", newline="") as f:
    out = csv.writer(f)
    out.writerow(["iteration"] + [t.split("/")[1] for t in tags])
    for s in keep:
        out.writerow([s] + [f"{series[t].get(s, float('nan')):.3f}" for t in tags])
