"""Clocks for the control loop: real time with absolute deadlines (no drift), or a simulator's lockstep clock."""

from __future__ import annotations

import time


class RealClock:
    """Monotonic time; ``sleep_until`` sleeps to just before the deadline, then spins the last stretch.

    ``time.sleep`` alone overshoots a little typically and, on a virtual machine whose idle vCPU is descheduled, by
    tens of ms at p99 (the runtime benchmark's empty-loop row shows a machine's own figure). Spinning the final
    ``spin_s`` (default 2 ms) keeps the core awake across the deadline; at 50 Hz that is 10 % of one core.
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
