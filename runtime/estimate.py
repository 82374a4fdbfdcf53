"""External sources for state a robot does not measure: the trunk's linear velocity, for layouts that read it.

A real Go2 reports no base linear velocity; a state estimator (leg odometry + IMU, a motion-capture bridge) can, and
``unilegs-run --hal go2 --lin-vel-source zenoh`` takes it from zenoh key ``unilegs/base_lin_vel`` (under the same
``--key-prefix`` and session options as the robot link): JSON ``[vx, vy, vz]``, body frame, m/s. A value older than
``timeout_s`` (default 100 ms) is no value: the loop then has no base_lin_vel for the policy and damps, it never
feeds a stale velocity to a policy that trusts it.
"""

from __future__ import annotations

import json
import threading

import numpy as np

LIN_VEL_KEY = "unilegs/base_lin_vel"


class StreamedVector:
    """The latest 3-vector from elsewhere with its arrival time on the caller's clock; None once older than
    ``timeout_s``. Thread-safe: set from a subscriber thread, read by the loop."""

    def __init__(self, clock_now, timeout_s: float = 0.1) -> None:
        self.timeout_s, self._now = timeout_s, clock_now
        self._lock = threading.Lock()
        self._value: np.ndarray | None = None
        self._stamp = 0.0
        self.rejected = 0

    def offer(self, payload: bytes) -> None:
        """A sample's payload: JSON [x, y, z], finite; anything else is counted and dropped."""
        try:
            v = np.asarray(json.loads(payload), dtype=np.float64)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ValueError(v)
        except (ValueError, TypeError):  # json.JSONDecodeError is a ValueError
            self.rejected += 1
            return
        with self._lock:
            self._value, self._stamp = v, self._now()

    def latest(self, now: float) -> np.ndarray | None:
        with self._lock:
            value, stamp = self._value, self._stamp
        return None if value is None or now - stamp > self.timeout_s else value.copy()

    def close(self) -> None:
        pass


class ZenohLinVel(StreamedVector):
    """Base linear velocity from zenoh key ``<prefix>/unilegs/base_lin_vel``, over a session like the robot link's."""

    def __init__(self, clock_now, opts, timeout_s: float = 0.1) -> None:
        super().__init__(clock_now, timeout_s)
        from unilegs.hal.go2.transport import open_session

        self.key = opts.key(LIN_VEL_KEY)
        self._session = open_session(opts)
        self._sub = self._session.declare_subscriber(self.key, lambda s: self.offer(s.payload.to_bytes()))

    def close(self) -> None:
        self._sub.undeclare()
        self._session.close()
