"""Session 13: re-print a Table III Markdown file from its JSON with the current ``format_table`` (after the review
mend of ``difference_se``; the evaluations themselves are unchanged), keeping the file's caption.

    python benchmarks/results/session13/retable.py benchmarks/results/session13/table3_flat_64 ...
"""

import json
import sys
from pathlib import Path

from unilegs.training.distill import format_table

for prefix in map(Path, sys.argv[1:]):
    table = json.loads(prefix.with_suffix(".json").read_text())
    first = next(iter(table.values()))
    students = [k[: -len("_se")] for k in first if k.endswith("_se")]
    caption = prefix.with_suffix(".md").read_text().split("\n\n", 1)[0]
    prefix.with_suffix(".md").write_text(f"{caption}\n\n{format_table(table, students)}\n")
    print(f"wrote {prefix.with_suffix('.md')}")
