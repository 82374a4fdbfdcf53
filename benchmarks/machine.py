"""One line naming the machine a benchmark ran on, printed first by the benchmarks whose figures depend on it.

Why: figures from different sessions are compared in the README, and the "same" 2-core VM is not always the same
CPU: torch's training steps ran ~4x slower on an AVX2-only host than on one with AVX-512 (the student benchmark's
rows of both are in the README). Only figures of the same line are comparable.
"""

from __future__ import annotations

import os
import platform
from pathlib import Path


def cpu_model() -> str:
    """The CPU's model name as the kernel reports it (``platform.processor()`` is often empty on Linux)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def describe() -> str:
    import torch

    return (
        f"machine: {cpu_model()}, {os.cpu_count()} cores, torch {torch.__version__} "
        f"(kernels {torch.backends.cpu.get_cpu_capability()}), {torch.get_num_threads()} torch threads"
    )
