"""torchrun's process layout (``WORLD_SIZE``, ``RANK``, ``LOCAL_RANK``), read from the environment as rsl-rl-lib's
``OnPolicyRunner`` reads it: one process per GPU, rank 0 writes the logs, the config and the checkpoints."""

from __future__ import annotations

import os


def world_size() -> int:
    return int(os.environ.get("WORLD_SIZE", "1"))


def rank() -> int:
    return int(os.environ.get("RANK", "0"))


def is_main() -> bool:
    return rank() == 0
