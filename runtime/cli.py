"""``unilegs-run``: run a policy (or the stand controller) on a simulated or real robot through the HAL.

    unilegs-run --hal sim                      # simulated Go2, headless, real time, until Ctrl-C
    unilegs-run --hal sim --robot a1 --duration 10 --cmd 0.5,0,0 --record run.mcap
    unilegs-run --hal go2 --policy student_go2.onnx   # a real Go2 (or `unilegs-emulate go2`) over zenoh

Order of operations: load the robot description -> load and check the policy against it -> open the HAL (state only)
-> wait for state -> enable motors -> loop. A policy that does not fit the robot is refused before the HAL is opened.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from importlib import resources
from pathlib import Path

import numpy as np

from unilegs.checks import OneLineParser, number
from unilegs.contract import ContractError
from unilegs.hal.base import HalError
from unilegs.robot import COMMAND_AXES, DescriptionError, load_robot
from unilegs.runtime.loop import MAX_RATE_HZ, ControlLoop, LoopConfig, StartupError
from unilegs.runtime.operator import (
    CombinedInput,
    FixedCommand,
    Go2RemoteInput,
    KeyboardCommand,
    ZenohCommand,
    parse_cmd,
)
from unilegs.runtime.safety import SafetyConfig

EXIT_OK, EXIT_USAGE, EXIT_REFUSED, EXIT_FAULT = 0, 2, 3, 4
STATE_FIELDS = {"sim": {"base_lin_vel"}, "go2": set(), "can": set()}
"""Optional ``RobotState`` fields each backend fills (a layout term that needs another one is refused)."""


def shipped_policy(robot: str) -> Path | None:
    """The student exported for ``robot`` that ships with the package, if any."""
    p = resources.files("unilegs.configs").joinpath("policies", f"student_{robot}.onnx")
    return Path(str(p)) if p.is_file() else None


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog="unilegs-run", description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--hal", choices=["sim", "go2", "can"], default="sim", help="hardware backend (default: sim)")
    p.add_argument("--robot", default="go2", help="robot description name or .toml path (default: go2)")
    p.add_argument("--policy", help="exported ONNX policy (default: the shipped student for the robot, if any)")
    p.add_argument("--no-policy", action="store_true", help="run the stand controller only")
    p.add_argument("--cmd", default="0,0,0", help="fixed velocity command vx,vy,wz (default 0,0,0)")
    p.add_argument("--keyboard", action="store_true", help="teleoperate from this terminal")
    p.add_argument(
        "--zenoh-cmd", action="store_true", help="also take velocity commands from zenoh key unilegs/cmd_vel"
    )
    p.add_argument("--duration", type=float, help="seconds to run, then damp and exit (default: until Ctrl-C)")
    p.add_argument("--rate", type=float, help="control rate in Hz (default: the policy's)")
    p.add_argument("--record", help="write an MCAP recording of the run to this path")
    p.add_argument(
        "--manual",
        action="store_true",
        help="wait for operator stand/walk requests instead of stepping through them (default for go2)",
    )
    p.add_argument("--max-tilt", type=float, default=60.0, help="tilt cut-off in degrees (default 60)")
    p.add_argument("--stale-ms", type=float, help="stale-state watchdog in ms (default: 100 for go2, 250 for sim)")
    p.add_argument(
        "--overrun-ms",
        type=float,
        help="loop-overrun watchdog: DAMP when a tick starts this late (default: 50 for go2, 250 for sim)",
    )
    p.add_argument(
        "--warm-ms",
        type=float,
        default=LoopConfig.warm_s * 1e3,
        help="in WALK, rehearse the tick (policy included, results discarded) to end this long before "
        f"each deadline, so the tick starts with warm caches (default {LoopConfig.warm_s * 1e3:g}; "
        "0: off)",
    )
    sim = p.add_argument_group("sim backend")
    sim.add_argument(
        "--model",
        default="builtin",
        help="MuJoCo model: builtin (built from the description), menagerie (MuJoCo Menagerie's), or "
        "the path of an MJCF robot or scene file (joints mapped by name, its joint dynamics kept)",
    )
    sim.add_argument("--viewer", action="store_true", help="open the MuJoCo viewer (needs a display)")
    sim.add_argument("--lockstep", action="store_true", help="simulated time, as fast as possible (no real time)")
    go2 = p.add_argument_group("go2 backend (zenoh)")
    go2.add_argument(
        "--connect", action="append", default=[], help="zenoh endpoint to connect to, e.g. tcp/192.168.123.18:7447"
    )
    go2.add_argument("--listen", action="append", default=[], help="zenoh endpoint to listen on (default loopback)")
    go2.add_argument("--key-prefix", default="", help="zenoh-bridge-dds scope, e.g. go2 -> go2/rt/lowstate")
    go2.add_argument("--port", type=int, default=7447, help="loopback port of the default endpoint (default 7447)")
    go2.add_argument("--zenoh-config", help="zenoh JSON5 config file (TLS, access control); flags apply over it")
    go2.add_argument(
        "--max-state-age-ms",
        type=float,
        help="link supervision: DAMP when LowState stays older than this, estimated from the robot's "
        "tick against the local clock (default: 2 control periods, 40 ms at 50 Hz)",
    )
    go2.add_argument(
        "--lin-vel-source",
        choices=["zenoh"],
        help="base linear velocity for a layout that reads it, from a state estimator on zenoh key "
        "[<key-prefix>/]unilegs/base_lin_vel (JSON [vx, vy, vz], body frame, m/s; this link's options)",
    )
    go2.add_argument(
        "--lin-vel-timeout-ms",
        type=float,
        default=100.0,
        help="an estimator value older than this is none: the loop damps (default 100)",
    )
    can = p.add_argument_group("can backend (MIT-mode motors)")
    can.add_argument("--can-config", help="TOML: interface, channel, rate_hz, [defaults], [motors.<joint>] id = ...")
    return p


def check_numbers(args: argparse.Namespace, rate_hz: float) -> None:
    """Every numeric flag finite and in its range, with a one-line ``ValueError`` naming the flag (before any HAL
    opens). ``rate_hz`` is the rate the loop will run at (``--rate`` or the policy's)."""
    period_ms = 1e3 / number("--rate", rate_hz, 0.0, MAX_RATE_HZ, lo_open=True, unit="Hz")
    if args.duration is not None:
        number("--duration", args.duration, 0.0, 1e7, lo_open=True, unit="s")
    number("--max-tilt", args.max_tilt, 0.0, 90.0, lo_open=True, unit="deg")
    # a stale limit under one period would fault on every tick: the state only needs to be fresh once per tick
    for flag, value in (
        ("--stale-ms", args.stale_ms),
        ("--overrun-ms", args.overrun_ms),
        ("--max-state-age-ms", args.max_state_age_ms),
    ):
        if value is not None:
            number(
                flag,
                value,
                period_ms if flag == "--stale-ms" else 0.0,
                10_000.0,
                lo_open=flag != "--stale-ms",
                unit="ms",
            )
    number("--warm-ms", args.warm_ms, 0.0, 0.5 * period_ms, unit="ms (at most half a control period)")
    number("--port", args.port, 1, 65535, integer=True)


def make_hal(args: argparse.Namespace, desc):
    if args.hal == "can":
        import tomllib

        from unilegs.hal.can.backend import CanHal

        if not args.can_config:
            raise ValueError("--hal can needs --can-config FILE.toml (bus, motor ids and ranges; see hal/README.md)")
        try:
            config = tomllib.loads(Path(args.can_config).read_bytes().decode("utf-8"))
        except UnicodeDecodeError as e:
            raise ValueError(f"cannot read --can-config {args.can_config}: not UTF-8 text (offset {e.start})") from e
        except (OSError, tomllib.TOMLDecodeError) as e:
            raise ValueError(f"cannot read --can-config {args.can_config}: {e}") from e
        return CanHal(list(desc.joint_names), config)
    if args.hal == "sim":
        from unilegs.hal.sim import SimHal

        return SimHal(desc, model=args.model, realtime=not args.lockstep, viewer=args.viewer)
    from unilegs.hal.go2.backend import Go2Hal
    from unilegs.hal.go2.transport import ZenohOptions, link_warning

    opts = ZenohOptions(
        connect=tuple(args.connect) or None,
        listen=tuple(args.listen) or None,
        prefix=args.key_prefix or None,
        config_file=args.zenoh_config,
        port=args.port,
    )
    stale = (args.stale_ms if args.stale_ms is not None else 100.0) / 1e3
    age = args.max_state_age_ms / 1e3 if args.max_state_age_ms is not None else 2.0 / args.rate_hz
    warning = link_warning(opts)
    if warning:
        print(f"unilegs-run: WARNING: {warning}", file=sys.stderr)
    return Go2Hal(list(desc.joint_names), opts, damp_kd=desc.damp_kd, state_timeout_s=stale, max_state_age_s=age)


def main(argv: list[str] | None = None) -> int:
    try:
        return _main(argv)
    except KeyboardInterrupt:  # Ctrl-C while loading (the loop and the startup handle their own): no traceback
        print("unilegs-run: interrupted; no motor was enabled", file=sys.stderr)
        return 130


def _clip_to_ranges(velocity, desc):
    """``--cmd`` inside the robot's command ranges (the loop clips every command there anyway), with a note where it
    was outside, so the run and its summary show the command the policy gets, not one it never sees."""
    lo, hi = desc.command_bounds
    clipped = np.clip(velocity, lo, hi)
    for name, given, got, a, b in zip(COMMAND_AXES, velocity, clipped, lo, hi, strict=True):
        if given != got:
            print(f"unilegs-run: --cmd {name} {given:g} is outside {desc.name}'s range [{a:g}, {b:g}]; using {got:g}")
    return tuple(float(v) for v in clipped)


def _main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        desc = load_robot(args.robot)
        velocity = parse_cmd(args.cmd)
    except (DescriptionError, ValueError) as e:
        print(f"unilegs-run: {e}", file=sys.stderr)
        return EXIT_USAGE
    velocity = _clip_to_ranges(velocity, desc)

    policy = None
    policy_path = None if args.no_policy else (args.policy or shipped_policy(desc.name))
    if policy_path is None:
        why = (
            "--no-policy"
            if args.no_policy
            else ("no trained policy ships for this robot and none was given (--policy FILE.onnx)")
        )
        print(f"unilegs-run: {why}; running the stand controller only")
    else:
        from unilegs.runtime.policy import OnnxPolicy

        try:
            policy = OnnxPolicy.load(policy_path, desc)
        except ContractError as e:
            print(f"unilegs-run: refusing policy {policy_path}: {e}", file=sys.stderr)
            return EXIT_REFUSED
        if not 0 < args.lin_vel_timeout_ms < float("inf"):  # NaN fails this too
            print(
                f"unilegs-run: --lin-vel-timeout-ms must be a positive number, got {args.lin_vel_timeout_ms}",
                file=sys.stderr,
            )
            return EXIT_USAGE
        provided = STATE_FIELDS[args.hal] | ({"base_lin_vel"} if args.lin_vel_source else set())
        missing = sorted(policy.layout.needs - provided)
        if missing:  # refused before any HAL is made: no real robot measures these, only an estimator can
            print(
                f"unilegs-run: refusing policy {policy_path}: layout {policy.layout.name} reads {', '.join(missing)}, "
                f"which --hal {args.hal} does not provide (--hal sim has it from the simulator's truth; on a robot "
                "give --lin-vel-source zenoh with an estimator publishing it)",
                file=sys.stderr,
            )
            return EXIT_REFUSED
        print(
            f"unilegs-run: policy {policy_path} ({policy.meta.get('robot')}, {policy.obs_size} obs, "
            f"layout {policy.layout.name})"
        )

    args.rate_hz = (
        args.rate if args.rate is not None else (policy.meta["control_hz"] if policy is not None else desc.control_hz)
    )
    try:
        check_numbers(args, args.rate_hz)
        # A simulated robot stalls with the process that runs it, so the sim defaults only catch real hangs; on a
        # robot the tight defaults apply (the go2 backend keeps republishing the last target at 500 Hz in between).
        stale_ms = args.stale_ms if args.stale_ms is not None else (250.0 if args.hal == "sim" else 100.0)
        overrun_ms = args.overrun_ms if args.overrun_ms is not None else (250.0 if args.hal == "sim" else 50.0)
        safety = SafetyConfig(max_tilt_deg=args.max_tilt, stale_state_s=stale_ms / 1e3, overrun_s=overrun_ms / 1e3)
        config = LoopConfig(
            rate_hz=args.rate,
            duration_s=args.duration,
            auto=not (args.manual or args.hal != "sim"),
            safety=safety,
            warm_s=args.warm_ms / 1e3,
        )
        hal = make_hal(args, desc)
    except (DescriptionError, ValueError, HalError) as e:
        print(f"unilegs-run: {e}", file=sys.stderr)
        return EXIT_USAGE
    recorder = None
    if args.record:  # before the HAL opens: an unwritable path is a usage error, not a run that records nothing
        from unilegs.runtime.telemetry import McapRecorder

        try:
            recorder = McapRecorder(
                args.record, {"robot": desc.name, "hal": args.hal, "policy": str(policy_path or "")}
            )
        except OSError as e:
            print(
                f"unilegs-run: cannot record to {args.record}: "
                f"{e.strerror + (f' ({e.filename})' if e.filename else '') if e.strerror else e}",
                file=sys.stderr,
            )
            hal.close()
            return EXIT_USAGE
    stop = {"reason": "Ctrl-C", "loop": None}
    previous = _on_sigterm(stop)
    try:
        return _run(args, desc, policy, velocity, hal, recorder, config, stop)
    except KeyboardInterrupt:  # Ctrl-C / SIGTERM before the loop started (the HAL is closed, motors damped)
        print(f"unilegs-run: stopped by {stop['reason']} before the control loop started", file=sys.stderr)
        return EXIT_REFUSED
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _zenoh_options(args):
    """The robot link's zenoh options (flags of the go2 group), for another session to the same network."""
    from unilegs.hal.go2.transport import ZenohOptions

    return ZenohOptions(
        connect=tuple(args.connect) or None,
        listen=tuple(args.listen) or None,
        prefix=args.key_prefix or None,
        config_file=args.zenoh_config,
        port=args.port,
    )


def _on_sigterm(stop: dict):
    """SIGTERM is handled like Ctrl-C: the loop damps, prints its summary and closes the recording. Returns the
    previous handler (None off the main thread, where signals cannot be handled)."""

    def handler(signum, frame):
        stop["reason"] = "SIGTERM"
        if stop["loop"] is not None:
            stop["loop"].stop_reason = "SIGTERM"
        raise KeyboardInterrupt

    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, handler)


def _run(args, desc, policy, velocity, hal, recorder, config, stop) -> int:
    sources = [FixedCommand(velocity)]
    loop = lin_vel = achieved = None
    try:
        try:
            hal.open()
        except Exception as e:  # HalError with the key it waited for and how to start the other end
            print(f"unilegs-run: cannot open the {args.hal} backend: {e}", file=sys.stderr)
            return EXIT_REFUSED
        clock = getattr(hal, "clock", None)
        if args.keyboard:
            sources.insert(0, KeyboardCommand(desc.command_ranges))
        if args.zenoh_cmd:
            from unilegs.runtime.clock import RealClock

            sources.insert(0, ZenohCommand((clock or RealClock()).now, timeout_s=config.safety.command_timeout_s))
        if args.hal == "go2":
            sources.insert(0, Go2RemoteInput(hal, desc.command_ranges))  # the wireless remote in LowState
        if args.lin_vel_source:
            from unilegs.runtime.clock import RealClock
            from unilegs.runtime.estimate import ZenohLinVel

            try:
                lin_vel = ZenohLinVel((clock or RealClock()).now, _zenoh_options(args), args.lin_vel_timeout_ms / 1e3)
            except (ConnectionError, ValueError) as e:  # the motors are not enabled yet
                print(f"unilegs-run: --lin-vel-source zenoh: {e}", file=sys.stderr)
                return EXIT_REFUSED
        if args.hal == "sim":  # the simulator knows the truth: achieved vs commanded velocity in the summary
            from unilegs.runtime.achieved import AchievedVelocity

            achieved = AchievedVelocity(hal, recorder)
        loop = ControlLoop(
            hal, desc, policy, CombinedInput(sources), clock, config, achieved or recorder, lin_vel_source=lin_vel
        )
        loop.stop_reason = stop["reason"]
        stop["loop"] = loop
        stats = loop.run()
    except (StartupError, HalError) as e:  # refused before any motor was enabled (no state, stale, lowcmd owner)
        print(f"unilegs-run: {e}", file=sys.stderr)
        return EXIT_REFUSED
    finally:
        hal.close()
        for s in sources:
            s.close()
        if lin_vel is not None:
            lin_vel.close()
        if recorder is not None:
            recorder.close()
    print(stats.summary(dict(loop.safety.counts)))
    if achieved is not None:
        print(achieved.summary())
    if recorder is not None:
        print(f"  recording       {args.record}")
    return EXIT_FAULT if loop.fault is not None and loop.fault.kind != "operator" else EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
