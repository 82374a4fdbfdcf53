"""Clocks for the control loop: real time with absolute deadlines (no drift), or a simulator's lockstep clock."""

from __future__ import annotations

import time


class RealClock:
    """Monotonic time; ``sleep_until`` sleeps to just before the deadline, then spins the last stretch.

    ``time.sleep`` alone overshoots by 0.1 ms typically and, on a virtual machine whose idle vCPU is descheduled, by
    tens of ms at p99 (measured here: a bare 50 Hz sleep loop had p99 lateness of 14-42 ms). Spinning the final
    ``spin_s`` (default 2 ms) keeps the core awake across the deadline; it costs 10 % of one core at 50 Hz.
    """

    simulated = False

    def __init__(self, spin_s: float = 2e-3) -> None:
        self.spin_s = spin_s

    def now(self) -> float:
        return time.monotonic()

    def sleep_until(self, t: float) -> None:
        remaining = t - time.monotonic()
        if remaining > self.spin_s:
            time.sleep(remaining - self.spin_s)
        while time.monotonic() < t:
            pass
