"""Session 11: float32 matrix-product throughput of torch (MKL) on this host, at the PPO update's shapes.

python benchmarks/results/session11_damped/gemm_probe.py THREADS   (output: gemm_probe.txt, quiet machine)
"""

import sys
import time

import torch

torch.set_num_threads(int(sys.argv[1]))
for n, k, m in [(2048, 2048, 2048), (1536, 237, 256), (1536, 256, 128)]:
    a = torch.randn(n, k)
    b = torch.randn(k, m)
    for _ in range(3):
        a @ b
    reps = max(3, int(2e10 / (2 * n * k * m)))
    t = time.perf_counter()
    for _ in range(reps):
        a @ b
    dt = time.perf_counter() - t
    print(f"threads {sys.argv[1]} {n}x{k}x{m}: {2 * n * k * m * reps / dt / 1e9:.1f} GFLOPS")
