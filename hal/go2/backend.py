"""``Go2Hal``: the Unitree Go2 over zenoh (zenoh-bridge-dds on the robot, or ``unilegs-emulate go2``).

Design decisions, and why:

* Joints are mapped by name, never by index: the description may list FL before FR (Isaac Gym / URDF order), the SDK
  is FR, FL, RR, RL. All 12 ``GO2_MOTOR_NAMES`` must appear exactly once, or the constructor refuses.
* Decoupled command rate: the robot expects a LowCmd every 2 ms, the policy runs at 50 Hz. ``write`` encodes and
  publishes at once (lowest latency), and a background thread republishes the latest frame whenever nothing was
  published for ``1 / cmd_rate_hz`` (default 500 Hz). The frame does not change between writes, so the encoded
  bytes (CRC included) are reused.
* What is published when: before ``enable()`` nothing (the robot may be under its own sport controller; we only
  listen). From ``enable()`` until the first ``write`` the damping command (the SDK's "passive" entry). After
  ``damp()`` only damping commands: kp = 0 and kd = ``damp_kd`` on the 12 motors, q = dq = tau = 0, forever, until
  ``close()``. The choice of frame and its publication happen under one lock, so once ``damp()`` returns no
  non-damping frame can follow.
* Own watchdog while ACTIVE (the runtime has its own; this one works even if the runtime thread hangs): LowState older
  than ``state_timeout_s``, or no ``write`` for ``command_timeout_s`` after the first one, switches to damping and is
  recorded in ``stats["faults"]``.
* Owner check: ``enable()`` listens on ``rt/lowcmd`` for ``owner_check_s`` and refuses if anyone else publishes there
  (another controller, or the robot's sport service routed by the bridge). Our own samples carry a zenoh attachment
  with a random session id and the monitor only accepts remote samples, so they are never mistaken for a foreign one.
  The monitor keeps running: a foreign sample while ACTIVE damps at once (``stats["foreign_lowcmd"]`` counts them).
  It sees what reaches our session, which is why the controller is a zenoh *client* by default: a peer-mode bridge
  (or emulator) does not forward one peer's samples to another peer, but it does route every publisher's samples to
  its clients. DDS writers on the robot are always seen (the bridge republishes them). What it cannot do: stop the
  other commander; only access control on the robot (mutual TLS + ACL, hal/README.md) keeps one out.
* Link supervision: each fresh LowState's ``tick`` (the robot's ms clock) is mapped onto the local clock through the
  least-delayed frame seen (the offset may drift by ``CLOCK_DRIFT``); a frame that arrives more than
  ``max_state_age_s`` after the robot sampled it is late. When every frame for ``2.5 * max_state_age_s`` is late (a
  slow or congested link, not a gap: gaps are the stale watchdog's), the HAL damps, and ``enable()`` refuses. A delay
  present from the very first frame cannot be told from a clock offset and is not seen. A tick going backwards (a
  replayed frame, a rebooted robot) is rejected (``stats["old_tick"]``).
* Frames that fail validation (size, encapsulation header, head, CRC) are dropped and counted by reason; ``read``
  only ever returns a state decoded from a valid frame. A valid frame whose ``tick`` equals the last one's (a frozen
  sender, a duplicate) is not fresh: it is counted in ``stats["repeated_tick"]`` and advances neither ``seq`` nor the
  state time, so a frozen robot goes stale instead of looking alive.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from collections.abc import Sequence

import numpy as np
import zenoh

from unilegs.checks import number
from unilegs.hal.base import HalError, HalInfo, HardwareInterface, JointCommand, Lifecycle, RobotState
from unilegs.hal.go2.messages import (
    GO2_LEGS,
    GO2_MOTOR_NAMES,
    LOWCMD_COLS,
    LOWSTATE_COLS,
    NUM_MOTORS,
    FrameError,
    LowCmd,
    LowState,
    Remote,
)
from unilegs.hal.go2.transport import ZenohOptions, open_session

_SC = LOWSTATE_COLS
CLOCK_DRIFT = 1e-3
"""s/s the robot-to-local clock offset may grow by: two crystals drift apart by up to ~100 ppm, and NTP slews
CLOCK_MONOTONIC by up to 500 ppm. A delay that grows slower than this is absorbed as drift; one that appears at once
(congestion, a 50 ms delay) is seen within ``2.5 * max_state_age_s``."""


def sdk_index_map(joint_names: Sequence[str]) -> np.ndarray:
    """``idx[i]`` = SDK motor slot of description joint ``i``; refuses unknown, duplicate or missing names."""
    names = list(joint_names)
    unknown = [n for n in names if n not in GO2_MOTOR_NAMES]
    if unknown:
        raise HalError(f"Go2 has no motor named {unknown}; expected names are {list(GO2_MOTOR_NAMES)}")
    dup = sorted({n for n in names if names.count(n) > 1})
    missing = [n for n in GO2_MOTOR_NAMES if n not in names]
    if dup or missing:
        raise HalError(f"the description must name each Go2 motor once: duplicated {dup}, missing {missing}")
    return np.array([GO2_MOTOR_NAMES.index(n) for n in names], dtype=np.intp)


class Go2Hal(HardwareInterface):
    """The Go2 low-level interface: LowState in, LowCmd out, over zenoh."""

    def __init__(
        self,
        joint_names: Sequence[str],
        zenoh_options: ZenohOptions | None = None,
        *,
        cmd_rate_hz: float = 500.0,
        state_timeout_s: float = 0.1,
        connect_timeout_s: float = 3.0,
        command_timeout_s: float | None = 0.5,
        damp_kd: float = 3.0,
        contact_threshold: float = 20.0,
        owner_check_s: float = 0.2,
        close_damp_s: float = 0.2,
        max_state_age_s: float | None = 0.04,
    ) -> None:
        number("cmd_rate_hz", cmd_rate_hz, 0.0, 2000.0, lo_open=True, unit="Hz")
        number("damp_kd", damp_kd, 0.0, 100.0, lo_open=True)
        for name, value in (
            ("state_timeout_s", state_timeout_s),
            ("command_timeout_s", command_timeout_s),
            ("max_state_age_s", max_state_age_s),
        ):
            if value is not None:
                number(name, value, 0.0, 60.0, lo_open=True, unit="s")
        for name, value in (
            ("connect_timeout_s", connect_timeout_s),
            ("owner_check_s", owner_check_s),
            ("close_damp_s", close_damp_s),
        ):
            number(name, value, 0.0, 600.0, unit="s")
        number("contact_threshold", contact_threshold, 0.0, 32767.0)
        self.joint_names = tuple(joint_names)
        self._idx = sdk_index_map(self.joint_names)
        legs = list(dict.fromkeys(n.split("_")[0] for n in self.joint_names))  # description leg order
        self._foot_idx = np.array([GO2_LEGS.index(leg) for leg in legs], dtype=np.intp)
        self.opts = zenoh_options or ZenohOptions()
        self.cmd_period = 1.0 / cmd_rate_hz
        self.state_timeout_s = state_timeout_s
        self.connect_timeout_s = connect_timeout_s
        self.command_timeout_s = command_timeout_s
        self.damp_kd = float(damp_kd)
        self.contact_threshold = contact_threshold
        self.owner_check_s = owner_check_s
        self.close_damp_s = close_damp_s
        self.max_state_age_s = max_state_age_s
        # how long the state age may stay above its bound: longer than a scheduler stall of this process (after one,
        # the queued frames are processed within milliseconds and the age drops back), short enough for 0.5 s
        self.state_age_hold_s = None if max_state_age_s is None else 2.5 * max_state_age_s
        self.lifecycle = Lifecycle.UNCONFIGURED
        self.session_id = os.urandom(16)  # tags our LowCmd samples (zenoh attachment)

        self._state_lock = threading.Lock()
        self._state: LowState | None = None
        self._state_t = 0.0
        self._seq = 0
        self._first_state = threading.Event()
        self._foreign_t = -1e9
        self._tick_ms: int | None = None  # the robot's tick, unwrapped (u32 ms wraps after 49.7 days)
        self._offset: float | None = None  # local clock - robot clock, the least-delayed frame's (drift allowed)
        self._offset_t = 0.0
        self._sample_t = 0.0  # local time at which the newest state was sampled on the robot (estimated)
        self._timely_t = 0.0  # local arrival of the last frame within max_state_age_s of its sampling
        self._controllers: set[str] = set()  # other unilegs controllers' session ids (liveliness tokens)
        self._token: zenoh.LivelinessToken | None = None
        self._stats: dict = self._fresh_stats()

        self._cmd_lock = threading.RLock()  # guards the target frame, every put and the lifecycle transitions
        self._target = LowCmd.go2()
        self._payload: bytes | None = None  # what the republish thread sends; None = nothing
        self._last_pub = 0.0
        self._last_write: float | None = None

        self._session: zenoh.Session | None = None
        self._pub: zenoh.Publisher | None = None
        self._subs: list = []
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @staticmethod
    def _fresh_stats() -> dict:
        return {
            "frames": 0, "repeated_tick": 0, "old_tick": 0, "bad_size": 0, "bad_header": 0, "bad_head": 0,
            "bad_crc": 0, "last_bad_frame": "", "late_frames": 0, "state_age_ms": 0.0, "max_state_age_ms": 0.0,
            "published": 0, "foreign_lowcmd": 0, "other_controllers": 0, "controllers_seen": 0, "faults": [],
        }  # fmt: skip

    # ---- HardwareInterface -------------------------------------------------------------------------------------

    @property
    def info(self) -> HalInfo:
        return HalInfo(
            name="go2",
            joint_names=self.joint_names,
            state_rate_hz=500.0,
            notes={"lowstate_key": self.opts.lowstate_key, "lowcmd_key": self.opts.lowcmd_key,
                   "cmd_rate_hz": 1.0 / self.cmd_period, "damp_kd": self.damp_kd},
        )  # fmt: skip

    @property
    def stats(self) -> dict:
        """Counters: valid frames, rejected frames by reason, published commands, foreign lowcmd samples, faults."""
        with self._state_lock:
            return {**self._stats, "faults": list(self._stats["faults"])}

    # ---- lifecycle hooks (the transitions, their guards and the latched DAMP are HardwareInterface's) ----------------
    def _lifecycle_guard(self) -> contextlib.AbstractContextManager[object]:
        return self._cmd_lock  # the republish thread reads lifecycle and payload together under it

    def on_configure(self) -> None:
        self._session = self._open_session()
        s = self._session
        self._subs = [
            s.declare_subscriber(self.opts.lowstate_key, self._on_state),
            s.declare_subscriber(self.opts.lowcmd_key, self._on_lowcmd, allowed_origin=zenoh.Locality.REMOTE),
            # every unilegs controller of this robot announces itself: two started together (neither publishing
            # yet, so the owner check sees nothing) both see the other's token and refuse to enable
            s.liveliness().declare_subscriber(self._controller_key("*"), self._on_controller, history=True),
        ]
        self._token = s.liveliness().declare_token(self._controller_key(self.session_id.hex()))
        self._pub = s.declare_publisher(
            self.opts.lowcmd_key,
            congestion_control=zenoh.CongestionControl.DROP,  # a late command is worthless; never block the loop
            priority=zenoh.Priority.REAL_TIME,
            express=True,  # no batching
        )
        if not self._first_state.wait(self.connect_timeout_s):
            msg = self._no_state_message()
            self._shutdown_session()
            raise HalError(msg)
        self._stop.clear()
        self._thread = threading.Thread(target=self._republish_loop, name="go2-lowcmd", daemon=True)
        self._thread.start()

    def _open_session(self) -> zenoh.Session:
        try:  # a client is retried until connect_timeout_s (the robot side may come up a moment later)
            return open_session(self.opts, retry_s=self.connect_timeout_s)
        except ConnectionError as e:
            raise HalError(f"{e}. {self._no_state_message(opened=False)}") from e

    def read(self) -> RobotState | None:
        with self._state_lock:
            st, t, seq = self._state, self._state_t, self._seq
        if st is None:
            return None
        m = st.motor_floats[self._idx]  # (12, words): one gather for q, dq, tau_est in description order
        imu = st.imu_floats.astype(np.float64)
        return RobotState(
            timestamp=t,
            q=m[:, _SC["q"]].astype(np.float64),
            dq=m[:, _SC["dq"]].astype(np.float64),
            tau_est=m[:, _SC["tau_est"]].astype(np.float64),
            quat=imu[0:4],
            gyro=imu[4:7],
            accel=imu[7:10],
            foot_contact=st.foot_force[self._foot_idx] > self.contact_threshold,
            seq=seq,
        )

    @property
    def remote(self) -> Remote | None:
        """The wireless remote from the latest valid LowState (None before the first)."""
        with self._state_lock:
            st = self._state
        return None if st is None else st.remote

    def on_activate(self) -> None:
        start = time.monotonic()
        time.sleep(self.owner_check_s)
        with self._state_lock:
            foreign_t, state_t, others = self._foreign_t, self._state_t, sorted(self._controllers)
        if others:
            raise HalError(
                f"another unilegs controller is connected to this robot (zenoh liveliness "
                f"{self._controller_key(others[0][:8] + '...')}); stop it first and enable again"
            )
        if foreign_t >= start - self.owner_check_s:
            raise HalError(
                f"another process is publishing {self.opts.lowcmd_key} (a sample arrived in the last "
                f"{2 * self.owner_check_s:.1f} s); close it first (another controller, or the robot's sport mode "
                "routed by the bridge: release it with the motion switcher) and enable again"
            )
        age = time.monotonic() - state_t
        if self.state_timeout_s is not None and age > self.state_timeout_s:
            raise HalError(
                f"LowState on {self.opts.lowstate_key} is stale ({age * 1e3:.0f} ms old, limit "
                f"{self.state_timeout_s * 1e3:.0f} ms); refusing to enable"
            )
        if self._link_late(time.monotonic()):
            raise HalError(
                f"LowState on {self.opts.lowstate_key} arrives late (the last frame {self.stats['state_age_ms']:.0f} "
                f"ms after the robot's tick, limit {self._ms(self.max_state_age_s)} ms); refusing to enable"
            )
        with self._cmd_lock:  # start from damping; the base class makes it ACTIVE under the same lock
            self._set_damping_frame()
            self._last_write = None
            self._publish()

    def on_write(self, cmd: JointCommand) -> None:
        n = len(self.joint_names)
        try:  # rows in LowCmd motor column order: q, dq, tau, kp, kd
            a = np.array((cmd.q, cmd.dq, cmd.tau_ff, cmd.kp, cmd.kd), dtype=np.float64)
        except ValueError:
            a = None
        if a is None or a.shape != (5, n):
            raise HalError(f"JointCommand fields must all have shape ({n},)")
        if not np.isfinite(a).all() or (a[3:] < 0).any():
            self._fault("write() got a non-finite command or negative gains")
            raise HalError("refused a non-finite command or negative gains; the HAL is now damping")
        with self._cmd_lock:
            if self.lifecycle is not Lifecycle.ACTIVE:  # damped by the watchdog meanwhile
                return
            self._target.motor_floats[self._idx, 1:6] = a.T  # one scatter into the SDK slots
            self._payload = self._target.encode()
            self._last_write = time.monotonic()
            self._publish()

    def on_damp(self) -> None:
        with self._cmd_lock:
            if self._pub is None:
                return
            self._set_damping_frame()
            self._publish()

    def on_cleanup(self) -> None:
        if self._session is None:
            return
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        self._shutdown_session()

    # ---- internals ---------------------------------------------------------------------------------------------

    def _set_damping_frame(self) -> None:
        """Target := kp 0, kd damp_kd, q dq tau 0 on the 12 motors (caller holds _cmd_lock)."""
        mf = self._target.motor_floats
        mf[:, 1:6] = 0.0
        mf[:NUM_MOTORS, LOWCMD_COLS["kd"]] = self.damp_kd
        self._payload = self._target.encode()

    def _publish(self) -> None:
        """Put the current payload (caller holds _cmd_lock)."""
        if self._payload is None or self._pub is None:
            return
        self._pub.put(self._payload, attachment=self.session_id)
        self._last_pub = time.monotonic()
        self._stats["published"] += 1

    def _republish_loop(self) -> None:
        """Publish the latest frame on a fixed 1/cmd_rate_hz grid (drift-free), unless write() just did."""
        deadline = time.monotonic()
        while True:
            deadline += self.cmd_period
            now = time.monotonic()
            if now - deadline > self.cmd_period:  # fell behind (GIL, load): resynchronise, never burst
                deadline = now
            if self._stop.wait(max(deadline - now, 0.0)):
                return
            now = time.monotonic()
            self._watchdog(now)
            with self._cmd_lock:
                live = self.lifecycle in (Lifecycle.ACTIVE, Lifecycle.DAMPING) and self._payload is not None
                if live and now - self._last_pub >= 0.5 * self.cmd_period:
                    try:
                        self._publish()
                    except Exception as e:
                        self._stats["faults"].append(f"publish: {e!r}")

    def _watchdog(self, now: float) -> None:
        if self.lifecycle is not Lifecycle.ACTIVE:
            return
        with self._state_lock:
            state_age = now - self._state_t
        last_write = self._last_write
        if self.state_timeout_s is not None and state_age > self.state_timeout_s:
            self._fault(f"LowState stale for {state_age * 1e3:.0f} ms")
        elif self._link_late(now):
            self._fault(
                f"LowState late: every frame for {self._ms(self.state_age_hold_s)} ms arrived more than "
                f"{self._ms(self.max_state_age_s)} ms after the robot's tick said it was sampled (last "
                f"{self.stats['state_age_ms']:.0f} ms): a slow or congested link"
            )
        elif self.command_timeout_s is not None and last_write is not None:
            if now - last_write > self.command_timeout_s:
                self._fault(f"no write() for {(now - last_write) * 1e3:.0f} ms")

    def _link_late(self, now: float) -> bool:
        """True when frames keep arriving but none within ``max_state_age_s`` of its sampling for
        ``state_age_hold_s`` (no frames at all is the stale-state watchdog's case, with its own limit). A stall of
        this process is not a late link: the frames queued meanwhile are processed together and the newest of them
        is timely again."""
        hold = self.state_age_hold_s
        if self.max_state_age_s is None or hold is None:
            return False
        with self._state_lock:
            timely, last = self._timely_t, self._state_t
        return now - timely > hold and now - last < hold

    @staticmethod
    def _ms(seconds: float | None) -> str:
        return "-" if seconds is None else f"{seconds * 1e3:.0f}"

    def _fault(self, why: str) -> None:
        self.last_fault, self.last_fault_t = why, time.monotonic()
        with self._state_lock:
            self._stats["faults"].append(why)
        self.damp()

    def _on_state(self, sample: zenoh.Sample) -> None:
        t = time.monotonic()
        try:
            st = LowState.decode(sample.payload.to_bytes())
        except FrameError as e:
            with self._state_lock:
                self._stats[f"bad_{e.reason}"] += 1
                self._stats["last_bad_frame"] = str(e)
            return
        with self._state_lock:
            step = 1 if self._tick_ms is None else (st.tick - self._tick_ms) % (1 << 32)
            if step == 0:
                # Not fresh: the robot's ms tick did not move (a frozen sender, or a duplicated sample). Neither seq
                # nor the state time advances, so both watchdogs see the state go stale.
                self._stats["repeated_tick"] += 1
                return
            if step >= 1 << 31:  # older than the newest state (a reordered or replayed frame, a rebooted robot)
                self._stats["old_tick"] += 1
                return
            self._tick_ms = st.tick if self._tick_ms is None else self._tick_ms + step
            self._track_age(t)
            self._state, self._state_t = st, t
            self._seq += 1
            self._stats["frames"] += 1
        self._first_state.set()

    def _track_age(self, t: float) -> None:
        """Map the robot's tick onto the local clock (caller holds _state_lock). The offset is the smallest
        local-minus-robot time seen: the least-delayed frame. It may creep up by ``CLOCK_DRIFT`` (crystal drift, NTP
        slew), so a steady delay that starts mid-run shows as age for tens of seconds, not forever."""
        if self._tick_ms is None:  # called after a frame with a tick was taken
            return
        robot_t = self._tick_ms / 1e3
        offset = t - robot_t
        if self._offset is None:
            self._offset = offset
        else:
            self._offset = min(self._offset + CLOCK_DRIFT * (t - self._offset_t), offset)
        self._offset_t = t
        self._sample_t = robot_t + self._offset
        age_ms = (t - self._sample_t) * 1e3
        self._stats["state_age_ms"] = round(age_ms, 3)
        self._stats["max_state_age_ms"] = round(max(self._stats["max_state_age_ms"], age_ms), 3)
        if self.max_state_age_s is not None and age_ms > self.max_state_age_s * 1e3:
            self._stats["late_frames"] += 1
        else:
            self._timely_t = t

    def _on_lowcmd(self, sample: zenoh.Sample) -> None:
        att = sample.attachment
        if att is not None and att.to_bytes() == self.session_id:
            return
        with self._state_lock:
            self._foreign_t = time.monotonic()
            self._stats["foreign_lowcmd"] += 1
        if self.lifecycle is Lifecycle.ACTIVE:  # a second commander appeared while we drive the robot
            self._fault(
                f"another process is publishing {self.opts.lowcmd_key} while we command the robot "
                "(a second controller); damping"
            )

    def _controller_key(self, session: str) -> str:
        return f"unilegs/controller/{self.opts.lowcmd_key}/{session}"

    def _on_controller(self, sample: zenoh.Sample) -> None:
        session = str(sample.key_expr).rsplit("/", 1)[-1]
        if session == self.session_id.hex():
            return
        with self._state_lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self._controllers.add(session)
                self._stats["controllers_seen"] += 1
            else:
                self._controllers.discard(session)
            self._stats["other_controllers"] = len(self._controllers)

    def _no_state_message(self, opened: bool = True) -> str:
        key, st = self.opts.lowstate_key, self.stats
        bad = {k: st[k] for k in ("bad_size", "bad_header", "bad_head", "bad_crc") if st[k]}
        scope = f" --scope {self.opts.prefix}" if self.opts.prefix else ""
        prefix = f" --key-prefix {self.opts.prefix}" if self.opts.prefix else ""
        why = f"; frames did arrive but were rejected {bad} (last: {st['last_bad_frame']})" if bad else ""
        head = (
            f"no valid LowState on zenoh key '{key}' within {self.connect_timeout_s:.1f} s "
            f"({self.opts.describe()}){why}"
            if opened
            else f"so no valid LowState on zenoh key '{key}' within {self.connect_timeout_s:.1f} s"
        )
        return (
            f"{head}. For a local test start the emulator: `unilegs-emulate go2` "
            f"(it serves tcp/127.0.0.1:{self.opts.port}). For the robot run zenoh-bridge-dds on it "
            f"(`zenoh-bridge-dds -d 0{scope} -l tcp/<robot-ip>:{self.opts.port} --no-multicast-scouting "
            f"--allow 'rt/lowstate|rt/lowcmd'`) and connect with "
            f"`unilegs-run --hal go2 --connect tcp/<robot-ip>:{self.opts.port}{prefix}`"
        )

    def _shutdown_session(self) -> None:
        with self._cmd_lock:
            pub, self._pub = self._pub, None
        token, self._token = self._token, None
        for ent in [*self._subs, pub, token]:
            try:
                if ent is not None:
                    ent.undeclare()
            except Exception:
                pass
        self._subs = []
        if self._session is not None:
            try:
                self._session.close()
            except Exception:
                pass
        self._session = None
