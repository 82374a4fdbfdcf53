"""Session 13: Table III under the training reward beside the paper's (Table II alone), from the four JSON tables.

python benchmarks/results/session13/compare_rewards.py
"""

import json
from pathlib import Path

import numpy as np

from unilegs.training.distill import row_label, table_sections

HERE = Path(__file__).parent
T, M = "transformer_dagger", "mlp_dagger"


def load(terrain: str, reward: str) -> dict:
    suffix = "_paper" if reward == "paper" else ""
    return json.loads((HERE / f"table3_{terrain}_64{suffix}.json").read_text())


def rows(table: dict) -> list[tuple[str, list[str]]]:
    """(label, row keys) for the training rows, their average, the held-out average and the Go2 rows."""
    sec = table_sections(table)
    out = [(row_label(k, table[k]), [k]) for k in sec["train"]] + [("*average, training*", sec["train"])]
    out += [("*average, held-out variants*", sec["held_out"])]
    return out + [(row_label(k, table[k]), [k]) for k in sec["test"] + sec["model"]]


def cell(table: dict, keys: list[str]) -> str:
    return " / ".join(f"{np.mean([table[k][s] for k in keys]):.3f}" for s in (T, M))


def main() -> None:
    tables = {(t, r): load(t, r) for t in ("flat", "mixed") for r in ("training", "paper")}
    print("| row | flat, training | flat, paper | mixed, training | mixed, paper |")
    print("|---|---|---|---|---|")
    for label, keys in rows(tables[("flat", "training")]):
        print(f"| {label} | " + " | ".join(cell(tab, keys) for tab in tables.values()) + " |")


if __name__ == "__main__":
    main()
