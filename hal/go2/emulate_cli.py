"""``unilegs-emulate go2``: run a simulated Go2 that speaks rt/lowstate / rt/lowcmd over zenoh.

    unilegs-emulate go2                                  # listens on tcp/127.0.0.1:7447
    unilegs-run --hal go2 --policy student_go2.onnx      # in another terminal: connects to it
    unilegs-emulate go2 --remote "1:L2+A,4:start,6:ly=0.5,12:L2+B"   # scripted wireless remote
    unilegs-emulate go2 --fault nan@5 --fault silence@8  # inject faults at given seconds

Faults (``--fault NAME[=VALUE]@SECONDS``, repeatable): drop=P, delay=MS, duplicate=P, corrupt=P, freeze, nan, silence.

``--report-every S`` prints one JSON line every S seconds (and a last one, ``"final": true``, at exit): time since
start, trunk height, trunk position ``pos`` (world x, y, z, m), ``yaw`` (rad), ``v_heading`` (forward, left velocity
in the heading frame, m/s), ``yaw_rate`` (rad/s), the largest kp of the last LowCmd, the remote keys held, the faults
on, and the counters
(``lowcmd_kp_after_damp``: stiff commands received after the controller went to damping; must stay 0).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
import sys
import time

from unilegs.checks import OneLineParser, number
from unilegs.hal.go2.emulator import EmulatorFaults, Go2Emulator, RemoteScript
from unilegs.hal.go2.transport import DEFAULT_PORT, ZenohOptions
from unilegs.robot import DescriptionError, load_robot

FAULTS = {
    "drop": ("drop", float),
    "delay": ("delay_s", lambda v: float(v) / 1e3),
    "duplicate": ("duplicate", float),
    "corrupt": ("corrupt", float),
    "freeze": ("freeze", None),
    "nan": ("nan", None),
    "silence": ("silence", None),
}


def parse_fault(text: str) -> tuple[float, str, object]:
    spec, _, at = text.partition("@")
    name, _, value = spec.partition("=")
    if name not in FAULTS:
        raise ValueError(f"unknown fault {name!r}; one of {', '.join(FAULTS)}")
    attr, conv = FAULTS[name]
    try:
        t = number("the time", float(at or 0.0), 0.0, 1e7, unit="s")
        if conv is None:
            return t, attr, True
        v = conv(value)
    except ValueError as e:
        raise ValueError(f"--fault {text!r}: {e}") from None
    if attr == "delay_s":
        number(f"--fault {text}: the delay", v * 1e3, 0.0, 60_000.0, unit="ms")
    else:  # probabilities
        number(f"--fault {text}: the probability", v, 0.0, 1.0)
    return t, attr, v


def main(argv: list[str] | None = None) -> int:
    ap = OneLineParser(
        prog="unilegs-emulate",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split("\n\n", 1)[1],
    )
    ap.add_argument("robot", choices=["go2"], help="the robot to emulate")
    ap.add_argument(
        "--model",
        default="builtin",
        help="builtin, menagerie, or the path of an MJCF robot or scene file (joints mapped by name)",
    )
    ap.add_argument("--port", type=int, default=DEFAULT_PORT, help="loopback port to listen on (default 7447)")
    ap.add_argument("--listen", action="append", help="explicit zenoh listen endpoint(s) instead of loopback")
    ap.add_argument("--key-prefix", default=None, help="serve keys under this prefix, like zenoh-bridge-dds --scope")
    ap.add_argument("--zenoh-config", help="zenoh JSON5 config file (TLS, access control)")
    ap.add_argument("--remote", default="", help="scripted wireless remote, e.g. '1:L2+A,4:start,6:ly=0.5'")
    ap.add_argument("--fault", action="append", default=[], help="inject a fault: NAME[=VALUE]@SECONDS")
    ap.add_argument("--cmd-timeout-ms", type=float, default=200.0, help="damp when LowCmd stops this long")
    ap.add_argument("--duration", type=float, help="exit after this many seconds")
    ap.add_argument("--report-every", type=float, metavar="S", help="print a JSON status line every S seconds")
    args = ap.parse_args(argv)
    try:
        number("--port", args.port, 1, 65535, integer=True)
        number("--cmd-timeout-ms", args.cmd_timeout_ms, 0.0, 60_000.0, lo_open=True, unit="ms")
        if args.duration is not None:
            number("--duration", args.duration, 0.0, 1e7, lo_open=True, unit="s")
        if args.report_every is not None:
            number("--report-every", args.report_every, 0.0, 3600.0, lo_open=True, unit="s")
        faults = sorted(parse_fault(f) for f in args.fault)
        remote = RemoteScript.parse(args.remote)
        desc = load_robot(args.robot)
    except (ValueError, DescriptionError) as e:
        print(f"unilegs-emulate: {e}", file=sys.stderr)
        return 2
    opts = ZenohOptions(
        port=args.port,
        listen=tuple(args.listen) if args.listen else None,
        prefix=args.key_prefix,
        config_file=args.zenoh_config,
        serve=True,
    )
    try:  # a model file that is missing or does not fit the Go2: one line, before anything is served
        emu = Go2Emulator(
            desc,
            args.model,
            opts,
            cmd_timeout_s=args.cmd_timeout_ms / 1e3,
            damp_kd=desc.damp_kd,
            remote=remote,
            faults=EmulatorFaults(),
        )
    except (ValueError, DescriptionError) as e:
        print(f"unilegs-emulate: {e}", file=sys.stderr)
        return 2
    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    try:
        emu.start()
    except (ValueError, ConnectionError) as e:  # a bad --zenoh-config, a port in use
        print(f"unilegs-emulate: {e}", file=sys.stderr)
        return 2
    print(
        f"unilegs-emulate: Go2 ({args.model}) publishing {opts.lowstate_key}, listening for {opts.lowcmd_key} on "
        f"{opts.describe()}",
        flush=True,
    )
    next_report = 0.0
    try:
        while not stop["now"]:
            t = time.monotonic() - emu.t0
            while faults and faults[0][0] <= t:
                _, attr, value = faults.pop(0)
                setattr(emu.faults, attr, value)
                print(f"unilegs-emulate: fault {attr}={value} at {t:.2f} s", flush=True)
            if args.report_every and t >= next_report:
                print(report(emu, t), flush=True)
                next_report = t + args.report_every
            if args.duration is not None and t >= args.duration:
                break
            time.sleep(0.01)
    except KeyboardInterrupt:
        pass
    finally:
        emu.stop()
        if args.report_every:
            print(report(emu, time.monotonic() - emu.t0, final=True), flush=True)
        print(f"unilegs-emulate: {emu.stats}, base height {emu.base_height:.3f} m", flush=True)
    return 0


def report(emu: Go2Emulator, t: float, final: bool = False) -> str:
    """One JSON status line (see ``--report-every``)."""
    remote = emu.remote.at(t)
    faults = {k: v for k, v in dataclasses.asdict(emu.faults).items() if v}
    line = {
        "t": round(t, 3),
        "base_height": round(emu.base_height, 4),
        **emu.trunk_motion(),
        "kp_max": emu.stats["last_kp_max"],
        "keys": [k for k, down in remote.buttons.items() if down],
        "faults": faults,
        "stats": {**emu.stats, "lowcmd_sources": dict(emu.stats["lowcmd_sources"])},
    }
    if final:
        line["final"] = True
    return json.dumps(line)


if __name__ == "__main__":
    sys.exit(main())
