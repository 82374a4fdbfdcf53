"""The fixed-rate control loop and its state machine.

    PASSIVE --stand--> STAND --walk--> WALK
       \\                 \\              \\
        +-----------------+--------------+--> DAMP  (any fault or operator stop, from any state; latched)

* PASSIVE: kp = 0, small kd; the motors only brake. Targets follow the measured pose.
* STAND: a ramp from the pose measured on entry to the default pose over ``stand_s`` (2 s), stand gains.
* WALK: the policy; observation, history, action mapping and gains from its layout (``unilegs.layout``: our
  contract, or the layout a wrapped file declares).
* DAMP: kp = 0, kd > 0 through ``hal.damp()``; nothing leaves it but the end of the run.

Each tick: wait for the absolute deadline (no drift) -> read state -> watchdogs -> operator input -> command for the
mode -> safety limits -> write -> record. Any exception inside a tick becomes a fault, so a robot-facing error always
ends in damping, never in an uncaught exception with the motors holding their last command.
"""

from __future__ import annotations

import enum
import gc
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from unilegs.checks import number
from unilegs.hal.base import HardwareInterface, JointCommand, Lifecycle, RobotState
from unilegs.layout import LayoutActionMapping, LayoutObservation, native_layout
from unilegs.robot import RobotDescription
from unilegs.runtime.interfaces import Clock, LinVelSource, Operator, Policy, Rehearsable, SelfDescribing
from unilegs.runtime.operator import DAMP, QUIT, STAND, WALK, FixedCommand, OperatorInput
from unilegs.runtime.safety import Fault, SafetyConfig, SafetyFilter
from unilegs.runtime.telemetry import McapRecorder, RunStats, hal_record

HAL_COUNTERS_S = 1.0
"""How often the backend's counters are recorded (``/unilegs/hal``)."""


class Mode(enum.Enum):
    PASSIVE = "PASSIVE"
    STAND = "STAND"
    WALK = "WALK"
    DAMP = "DAMP"


@dataclass
class LoopConfig:
    """How the loop runs; every field has a safe default."""

    rate_hz: float | None = None
    """Control rate; default: the policy's ``control_hz`` (else the robot's)."""
    duration_s: float | None = None
    """Stop (and damp) after this long; None runs until the operator quits."""
    auto: bool = True
    """Go PASSIVE -> STAND -> WALK by itself (sim); False waits for operator events (a real robot)."""
    passive_s: float = 1.0
    """With ``auto``: time in PASSIVE before standing up."""
    stand_s: float = 2.0
    """Duration of the stand-up ramp."""
    walk_after_s: float = 0.5
    """With ``auto``: hold the stand this long after the ramp before walking."""
    passive_kd: float = 0.5
    startup_timeout_s: float = 3.0
    """Wait at most this long for the first state before refusing to start."""
    exit_after_damp_s: float | None = None
    """End the run this long after entering DAMP (None: keep damping until the duration ends / operator quits)."""
    warm_s: float = 2e-3
    """In WALK, rehearse the tick's work so that it ends this long before each deadline (0: off); see
    ``ControlLoop._rehearse``."""
    safety: SafetyConfig = field(default_factory=SafetyConfig)

    def __post_init__(self) -> None:
        # a rate of 0 / nan / inf or a nan duration once ran at the wrong rate or hung the loop
        if self.rate_hz is not None:
            number("rate_hz", self.rate_hz, 0.0, MAX_RATE_HZ, lo_open=True, unit="Hz")
        if self.duration_s is not None:
            number("duration_s", self.duration_s, 0.0, 1e7, lo_open=True, unit="s")
        for name in ("passive_s", "walk_after_s"):
            number(name, getattr(self, name), 0.0, 3600.0, unit="s")
        number("stand_s", self.stand_s, 0.0, 60.0, lo_open=True, unit="s")
        number("passive_kd", self.passive_kd, 0.0, 100.0)
        number("startup_timeout_s", self.startup_timeout_s, 0.0, 600.0, lo_open=True, unit="s")
        if self.exit_after_damp_s is not None:
            number("exit_after_damp_s", self.exit_after_damp_s, 0.0, 3600.0, unit="s")
        number("warm_s", self.warm_s, 0.0, 0.1, unit="s")


MAX_RATE_HZ = 1000.0
"""Highest control rate accepted (the Go2 takes LowCmd at 500 Hz, a CAN bus of 12 motors tops out near 300 Hz)."""


class StartupError(RuntimeError):
    """The loop could not start (no state from the robot); no motor was enabled."""


class ControlLoop:
    """Runs one robot with one (optional) policy through a HAL."""

    def __init__(
        self,
        hal: HardwareInterface,
        desc: RobotDescription,
        policy: Policy | None = None,
        operator: Operator | None = None,
        clock: Clock | None = None,
        config: LoopConfig | None = None,
        recorder: McapRecorder | None = None,
        log: Callable[[str], None] = print,
        lin_vel_source: LinVelSource | None = None,
    ) -> None:
        from unilegs.runtime.clock import RealClock

        self.hal, self.desc, self.policy = hal, desc, policy
        self.operator = operator or FixedCommand()
        self.clock = clock or RealClock()
        self.cfg = config or LoopConfig()
        self.recorder, self.log = recorder, log
        # what the policy reads and how its actions map: its file's layout, or our contract (a stand-only run too)
        self.policy_layout = policy.layout if isinstance(policy, SelfDescribing) else native_layout(desc)
        rate = self.cfg.rate_hz or (self.policy_layout.control_hz if policy is not None else desc.control_hz)
        self.period = 1.0 / float(rate)
        self.safety = SafetyFilter(desc, self.cfg.safety)
        self.overrun_s = self.cfg.safety.overrun_s if self.cfg.safety.overrun_s is not None else 2.5 * self.period
        self.mapping = LayoutActionMapping(self.policy_layout)
        self.history = LayoutObservation(self.policy_layout)  # the newest frames, stacked as the policy reads them
        self.lin_vel = lin_vel_source  # base_lin_vel from an estimator (runtime/estimate.py) where the HAL has none
        self.kp_walk = self.policy_layout.to_robot(self.policy_layout.kp)
        self.kd_walk = self.policy_layout.to_robot(self.policy_layout.kd)
        self.cmd_lo, self.cmd_hi = desc.command_bounds
        self.stats = RunStats(period=self.period)
        self.mode = Mode.PASSIVE
        self.fault: Fault | None = None
        self._mode_since = 0.0
        self._stand_from: np.ndarray | None = None
        self._prev_target: np.ndarray | None = None
        self._prev_action = np.zeros(desc.num_joints)
        self._told_no_policy = False
        self._last_seq, self._last_fresh = -1, 0.0
        self._quit = False
        self._limit_logged: dict[str, float] = {}
        self._walk_started, self._walk_state = False, None
        self._warm_cmd, self._rehearse_s = np.zeros(3), 0.0
        self._overshoot = 0.0
        self.stop_reason = "Ctrl-C"  # what a KeyboardInterrupt means (the CLI maps SIGTERM onto it)

    # ---- mode changes ---------------------------------------------------------------------------------------------
    def _enter(self, mode: Mode, now: float, state: RobotState | None = None) -> None:
        if mode is self.mode:
            return
        self.stats.transitions.append((now - self.stats.start, self.mode.value, mode.value))
        self.log(f"unilegs: {self.mode.value} -> {mode.value}")
        if self.recorder:
            self.recorder.event(now, "transition", f"{self.mode.value}->{mode.value}")
        self.mode, self._mode_since = mode, now
        if mode is Mode.STAND and state is not None:
            self._stand_from = state.q.copy()
            self._prev_target = state.q.copy()
        if mode is Mode.WALK and state is not None:
            self._prev_action = self.mapping.to_action(self._prev_target if self._prev_target is not None else state.q)
            self._walk_started, self._walk_state = False, None
            self.history.restart()  # a layout's gait clock counts from the first WALK frame
        if mode is Mode.DAMP:
            self.hal.damp()

    def trigger_fault(self, fault: Fault, now: float) -> None:
        """Record a fault and latch DAMP (idempotent after the first)."""
        if self.fault is None:
            self.fault = fault
        self.stats.faults.append((now - self.stats.start, str(fault)))
        self.log(f"unilegs: FAULT {fault} -> DAMP")
        if self.recorder:
            self.recorder.event(now, "fault", str(fault))
        self._enter(Mode.DAMP, now)

    # ---- the loop -------------------------------------------------------------------------------------------------
    def start(self) -> RobotState:
        """Wait for the first state, then enable the motors in PASSIVE."""
        t_end = time.monotonic() + self.cfg.startup_timeout_s
        state = self.hal.read()
        while state is None and time.monotonic() < t_end:
            if self.clock.simulated:  # lockstep: time only moves when we advance it
                self.clock.sleep_until(self.clock.now() + 0.005)
            else:
                time.sleep(0.005)
            state = self.hal.read()
        if state is None:
            raise StartupError(
                f"no state from {self.hal.info.name} within {self.cfg.startup_timeout_s:.1f} s; motors were not enabled"
            )
        self.hal.enable()
        now = self.clock.now()
        self.stats.start = self._mode_since = now
        self._last_seq, self._last_fresh = state.seq, now
        self._prev_target = state.q.copy()
        if self.recorder:
            self.recorder.event(now, "transition", "->PASSIVE")
        return state

    def run(self) -> RunStats:
        self.start()
        gc.freeze()  # everything allocated so far is permanent: later collections stay short
        deadline = self.clock.now()
        t_stop = None if self.cfg.duration_s is None else deadline + self.cfg.duration_s
        next_counters = deadline
        try:
            while not self._quit:
                self._wait(deadline if t_stop is None else min(deadline, t_stop))
                now = self.clock.now()
                if t_stop is not None and now >= t_stop - 1e-9:
                    break
                if self._damp_expired(now):
                    break
                t0 = time.perf_counter()
                # a tick given up after a stall still counts: its overshoot is this tick's lateness (overrun watchdog)
                late = max(0.0, now - deadline, self._overshoot)
                self._overshoot = 0.0
                self.stats.late.append(late)
                self._tick(now, late)
                compute = time.perf_counter() - t0
                self.stats.compute.append(compute)
                deadline = self._next_deadline(deadline)
                if now >= next_counters:
                    self._hal_counters(now)
                    next_counters = now + HAL_COUNTERS_S
        except KeyboardInterrupt:
            self.stats.notes.append(f"stopped by {self.stop_reason}")
        finally:
            now = self.clock.now()
            if self.mode is not Mode.DAMP:
                self._enter(Mode.DAMP, now)
            self.stats.end = now
            self._hal_counters(now)
        return self.stats

    def _next_deadline(self, deadline: float) -> float:
        """The next deadline on the fixed grid. After a miss, the next grid point still ahead: a late tick is not
        followed by a burst of catch-up ticks (an overrun once fired 17 within 1 ms), and the phase is kept."""
        deadline += self.period
        now = self.clock.now()
        if now > deadline:
            self.stats.missed += 1
            self._overshoot = now - deadline  # how late the missed deadline would have been served
            skip = math.ceil((now - deadline) / self.period)
            self.stats.skipped += skip
            deadline += skip * self.period
        return deadline

    def _hal_counters(self, now: float) -> None:
        """The backend's counters (bad frames, repeated ticks, ...): into the recording at 1 Hz and the summary."""
        try:
            counters = getattr(self.hal, "stats", None)
            if not isinstance(counters, dict):
                return
            self.stats.hal_counters = hal_record(counters)
            if self.recorder:
                self.recorder.hal_counters(now, self.hal.info.name, counters)
        except Exception as e:  # noqa: BLE001  evidence must never stop the loop
            self.stats.hal_counters = {"counters": {}, "last_fault": f"counters unavailable: {e!r}"}

    def _wait(self, deadline: float) -> None:
        """Sleep to the deadline; in WALK, rehearse first, early enough to end ``warm_s`` before it."""
        if self.cfg.warm_s > 0 and self._walk_state is not None and self.mode is Mode.WALK:
            # the rehearsal's own duration is tracked as a decaying maximum (up at once, down 1 % a tick: about the
            # slowest of the last second), so a slow policy starts earlier instead of running into the deadline; one
            # that does not fit in half a period is skipped (and a single slow one, a stall of the machine, ages out)
            lead = self.cfg.warm_s + self._rehearse_s
            if lead > 0.5 * self.period:
                self._rehearse_s *= 0.99
            elif deadline - self.clock.now() > lead:
                self.clock.sleep_until(deadline - lead)
                t0 = time.perf_counter()
                self._rehearse()
                self._rehearse_s = max(time.perf_counter() - t0, 0.99 * self._rehearse_s)
        self.clock.sleep_until(deadline)

    def _rehearse(self) -> None:
        """Run the WALK tick's arithmetic on the last tick's state and discard every result; changes no loop state.

        Why: between two ticks the loop's code and data leave the CPU caches, and a tick in real time runs several
        times slower than back to back (figures: README, "Runtime benchmark"). Touching the same path just before the
        deadline brings them back, so the tick that follows is faster (``benchmarks/bench_runtime.py --warm-ms 0,2``).
        It costs one extra inference per tick. Only a policy with a ``warm`` method (one that promises to hold no
        state) is rehearsed.
        """
        if not isinstance(self.policy, Rehearsable):
            return
        warm, state = self.policy.warm, self._walk_state
        if state is None:
            return
        try:
            self.safety.check_state(state, check_tilt=True)
            self.observation_frame(state, self._warm_cmd)
            warm(self.history.flat()[0])
            target = self.mapping.to_targets(self._prev_action)
            self.safety.limit_targets(target, self._prev_target, state.q, self.kp_walk)
        except Exception:  # noqa: BLE001  the tick runs the same path next and turns any error into a fault
            pass

    def _damp_expired(self, now: float) -> bool:
        return (
            self.mode is Mode.DAMP
            and self.cfg.exit_after_damp_s is not None
            and now - self._mode_since >= self.cfg.exit_after_damp_s
        )

    def _tick(self, now: float, late: float) -> None:
        try:
            self._tick_inner(now, late)
        except Exception as e:  # every robot-facing error ends in damping
            self.trigger_fault(Fault("exception", f"{type(e).__name__}: {e}"), now)

    def _tick_inner(self, now: float, late: float) -> None:
        if late > self.overrun_s and self.mode is not Mode.DAMP:
            self.trigger_fault(
                Fault("overrun", f"tick started {late * 1e3:.1f} ms late (limit {self.overrun_s * 1e3:.1f} ms)"), now
            )
        state = self.hal.read()
        op = self.operator.poll(now)
        self._handle_events(op, now, state)
        if self.mode is Mode.DAMP:
            self._record(now, late, state, op, None, None)
            return
        if self.hal.lifecycle is Lifecycle.DAMPING:  # the backend damped by itself (its own link watchdog, a motor)
            why = getattr(self.hal, "last_fault", None) or "no reason given"
            self.trigger_fault(Fault("hal_damped", f"{self.hal.info.name} went to damping on its own ({why})"), now)
            self._record(now, late, state, op, None, None)
            return
        fault = self._watchdogs(state, now)
        if fault is not None:
            self.trigger_fault(fault, now)
            self._record(now, late, state, op, None, None)
            return
        self._auto_transitions(now, state)
        cmd, action = self._command(state, op, now)
        if self.mode is Mode.DAMP:  # the policy itself faulted
            self._record(now, late, state, op, None, None)
            return
        self.hal.write(cmd)
        self._record(now, late, state, op, cmd, action)

    def _handle_events(self, op: OperatorInput, now: float, state: RobotState | None) -> None:
        for ev in op.events:
            if ev == DAMP:
                self.trigger_fault(Fault("operator", "damp requested"), now)
            elif ev == QUIT:
                self._quit = True
            elif ev == STAND and self.mode is Mode.PASSIVE and state is not None:
                self._enter(Mode.STAND, now, state)
            elif ev == WALK and self.mode is Mode.STAND:
                self._start_walk(now, state)
            elif ev == STAND and self.mode is Mode.WALK and state is not None:
                self._enter(Mode.STAND, now, state)

    def _start_walk(self, now: float, state: RobotState | None) -> None:
        if self.policy is None:
            if not self._told_no_policy:
                self._told_no_policy = True
                self.stats.notes.append("walk requested but no policy is loaded: holding the stand")
                self.log("unilegs: no policy loaded (pass --policy FILE.onnx); holding the stand")
            return
        self._enter(Mode.WALK, now, state)

    def _auto_transitions(self, now: float, state: RobotState) -> None:
        if not self.cfg.auto:
            return
        since = now - self._mode_since
        if self.mode is Mode.PASSIVE and since >= self.cfg.passive_s:
            self._enter(Mode.STAND, now, state)
        elif self.mode is Mode.STAND and since >= self.cfg.stand_s + self.cfg.walk_after_s:
            self._start_walk(now, state)

    def _watchdogs(self, state: RobotState | None, now: float) -> Fault | None:
        if state is not None and state.seq != self._last_seq:
            self._last_seq, self._last_fresh = state.seq, now
        elif now - self._last_fresh > self.cfg.safety.stale_state_s:
            return Fault(
                "stale_state",
                f"no fresh state for {(now - self._last_fresh) * 1e3:.0f} ms "
                f"(limit {self.cfg.safety.stale_state_s * 1e3:.0f} ms)",
            )
        if state is None:
            return None
        return self.safety.check_state(state, check_tilt=self.mode in (Mode.STAND, Mode.WALK))

    def _command(self, state: RobotState, op: OperatorInput, now: float) -> tuple[JointCommand, np.ndarray | None]:
        n = self.desc.num_joints
        zeros = np.zeros(n)
        action = None
        if self.mode is Mode.PASSIVE:
            self._prev_target = state.q.copy()
            return JointCommand(
                q=state.q.copy(), dq=zeros, kp=zeros.copy(), kd=np.full(n, self.cfg.passive_kd), tau_ff=zeros.copy()
            ), None
        if self.mode is Mode.STAND:
            alpha = min(1.0, (now - self._mode_since) / self.cfg.stand_s)
            start = state.q if self._stand_from is None else self._stand_from  # set on entering STAND
            target = (1 - alpha) * start + alpha * self.desc.default_pose
            kp, kd = np.full(n, self.desc.stand_kp), np.full(n, self.desc.stand_kd)
        else:  # WALK
            self._walk_state = state  # what the next rehearsal works on
            frame = self.observation_frame(state, op.velocity)
            if not self._walk_started:
                self.history.reset(frame[None])
                self._walk_started = True
            else:
                self.history.push(frame[None])
            if self.policy is None:  # _start_walk never enters WALK without one; a fault, not a crash, if it did
                self.trigger_fault(Fault("no_policy", "WALK without a policy"), now)
                return JointCommand.damping(n, self.desc.damp_kd), None
            action = np.asarray(self.policy(self.history.flat()[0]), dtype=np.float64)
            if not np.all(np.isfinite(action)):
                self.trigger_fault(Fault("nan_policy", "policy output is not finite"), now)
                return JointCommand.damping(n, self.desc.damp_kd), None
            action = self.mapping.clip(action)  # the layout's action clip ([-1, 1] for ours); policy joint order
            self._prev_action = action
            target = self.mapping.to_targets(action)
            kp, kd = self.kp_walk, self.kd_walk
        target = self.safety.clamp_targets(target, self._prev_target, state.q, kp)
        self._log_limits(now)
        self._prev_target = target
        return JointCommand(q=target, dq=zeros, kp=kp, kd=kd, tau_ff=zeros.copy()), action

    def _log_limits(self, now: float) -> None:
        """Record every limit that acted this tick (telemetry always; the console at most once a second per limit)."""
        for name, acted in self.safety.acted.items():
            count = self.safety.counts[name]
            if self.recorder:
                self.recorder.event(now, "limit", f"{name}: {acted} joint(s) clamped")
            if now - self._limit_logged.get(name, -1e9) >= 1.0:
                self._limit_logged[name] = now
                self.log(f"unilegs: safety limit {name} acted on {acted} joint(s) (total {count})")

    def observation_frame(self, state: RobotState, velocity: np.ndarray) -> np.ndarray:
        """The policy's newest frame from a HAL state (its layout's terms: IMU gyro and quaternion, joints, command,
        last action, ...); for our own contract exactly ``contract.observation_frame``."""
        velocity = np.clip(velocity, self.cmd_lo, self.cmd_hi)
        lin_vel = None if self.lin_vel is None else self.lin_vel.latest(self.clock.now())
        return self.history.frame(state, velocity, self._prev_action, lin_vel)

    def _record(
        self,
        now: float,
        late: float,
        state: RobotState | None,
        op: OperatorInput,
        cmd: JointCommand | None,
        action: np.ndarray | None,
    ) -> None:
        if self.recorder is None:
            return
        rec = {"t": now, "mode": self.mode.value, "late_ms": late * 1e3, "cmd_vel": op.velocity}
        if state is not None:
            rec |= {"q": state.q, "dq": state.dq, "tau_est": state.tau_est, "quat": state.quat, "gyro": state.gyro}
        if cmd is not None:
            rec |= {"q_target": cmd.q, "kp": cmd.kp, "kd": cmd.kd}
        if action is not None:
            rec["action"] = action
        self.recorder.tick(now, rec)
