"""Go2 wire cost: codec micro-benchmarks, and state -> command latency through zenoh on loopback.

    python benchmarks/bench_go2_wire.py [--n 2000] [--modes bare,codec,hal]

1. Per message (median / p99 µs): SDK CRC of a LowCmd, LowCmd fill + encode + CRC (fresh and reused buffer),
   LowState decode + CRC check + the arrays a HAL reads.
2. Round trip, two processes. This process plays the robot: it publishes a 1180-byte LowState (timestamp taken
   after encoding, right before ``put``) and waits for the 812-byte command that answers it. The other process is:
   * ``bare``:  a zenoh echo: the first 812 bytes of the received payload are put back (the zenoh floor);
   * ``codec``: decode + validate the LowState, build and encode a LowCmd (CRC) from it, put it;
   * ``hal``:   a real ``Go2Hal`` (its subscriber decodes, 500 Hz republish thread running); a second subscriber
     callback on the same key calls ``read()`` and ``write()``.
   The reply is matched by a sequence number carried in motor 0's q, so HAL republishes are not counted.
   "Added" = percentile(mode) - percentile(bare): what our stack costs on top of zenoh.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import socket
import struct
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # noqa: E402  (run from a checkout)

from unilegs.hal.go2.crc import crc32_struct  # noqa: E402
from unilegs.hal.go2.messages import GO2_MOTOR_NAMES, LowCmd, LowState  # noqa: E402


def stats_us(ns: list[int]) -> tuple[float, float]:
    a = np.asarray(ns, dtype=np.float64) / 1e3
    return float(np.median(a)), float(np.percentile(a, 99))


def timeit(fn, n: int) -> tuple[float, float]:
    for _ in range(min(200, n)):
        fn()
    out = []
    clock = time.perf_counter_ns
    for _ in range(n):
        t = clock()
        fn()
        out.append(clock() - t)
    return stats_us(out)


def micro(n: int) -> None:
    q12 = np.linspace(-1.0, 1.0, 12)
    reused = LowCmd.go2()

    def encode_fresh() -> bytes:
        c = LowCmd.go2()
        c.q[:12], c.dq[:12], c.kp[:12], c.kd[:12], c.tau[:12] = q12, 0.0, 20.0, 0.5, 0.0
        return c.encode()

    def encode_reused() -> bytes:
        c = reused
        c.q[:12], c.dq[:12], c.kp[:12], c.kd[:12], c.tau[:12] = q12, 0.0, 20.0, 0.5, 0.0
        return c.encode()

    st = LowState.go2()
    st.q[:12] = q12
    state_payload = st.encode()
    idx = np.arange(12)

    def decode_state():
        s = LowState.decode(state_payload)
        return (s.q[idx].astype(np.float64), s.dq[idx].astype(np.float64), s.tau_est[idx].astype(np.float64),
                s.quaternion.astype(np.float64), s.gyroscope.astype(np.float64), s.accelerometer.astype(np.float64))  # fmt: skip

    image = reused.c_image
    rows = [
        ("CRC LowCmd (808 B)", timeit(lambda: crc32_struct(image), n)),
        ("CRC LowState (1176 B)", timeit(lambda: crc32_struct(st.c_image), n)),
        ("LowCmd new + fill + encode + CRC", timeit(encode_fresh, n)),
        ("LowCmd reused + fill + encode + CRC", timeit(encode_reused, n)),
        ("LowState decode + checks + arrays", timeit(decode_state, n)),
    ]
    print(f"\nper message, {n} iterations (µs)        median      p99")
    for name, (med, p99) in rows:
        print(f"  {name:<36} {med:8.1f} {p99:8.1f}")


# ---- round trip ------------------------------------------------------------------------------------------------------


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def controller(mode: str, port: int, ready, done) -> None:
    import zenoh

    from unilegs.hal.base import JointCommand
    from unilegs.hal.go2.backend import Go2Hal
    from unilegs.hal.go2.transport import ZenohOptions, open_session

    zenoh.init_log_from_env_or("error")
    opts = ZenohOptions(port=port)
    if mode == "hal":
        hal = Go2Hal(GO2_MOTOR_NAMES, opts, command_timeout_s=None, state_timeout_s=1.0)
        hal.open()
        hal.enable()
        n = 12
        kp, kd, z = np.full(n, 20.0), np.full(n, 0.5), np.zeros(n)
        last = [0]

        def on_state(_sample) -> None:
            s = hal.read()
            if s is None or s.seq == last[0]:
                return
            last[0] = s.seq
            hal.write(JointCommand(q=s.q, dq=z, kp=kp, kd=kd, tau_ff=z))

        sub = hal._session.declare_subscriber(opts.lowstate_key, on_state)  # after the HAL's own: runs second
        ready.set()
        done.wait()
        sub.undeclare()
        hal.close()
        return
    session = open_session(opts)
    pub = session.declare_publisher(
        opts.lowcmd_key, congestion_control=zenoh.CongestionControl.DROP, priority=zenoh.Priority.REAL_TIME, express=True
    )
    cmd = LowCmd.go2()
    cmd.kp[:12], cmd.kd[:12] = 20.0, 0.5

    if mode == "bare":

        def on_state(sample) -> None:
            pub.put(sample.payload.to_bytes()[:812])

    else:

        def on_state(sample) -> None:
            st = LowState.decode(sample.payload.to_bytes())
            cmd.q[:12] = st.q[:12]
            pub.put(cmd.encode())

    session.declare_subscriber(opts.lowstate_key, on_state)
    ready.set()
    done.wait()
    session.close()


def round_trip(mode: str, n: int, warmup: int) -> list[int]:
    import zenoh

    from unilegs.hal.go2.transport import ZenohOptions, open_session

    zenoh.init_log_from_env_or("error")
    port = free_port()
    opts = ZenohOptions(serve=True, port=port)
    session = open_session(opts)
    ctx = mp.get_context("spawn")
    ready, done = ctx.Event(), ctx.Event()
    proc = ctx.Process(target=controller, args=(mode, port, ready, done), daemon=True)
    got = threading.Event()
    box: dict = {"want": -1.0, "t": 0}
    q_offset = 84 if mode == "bare" else 28  # motor 0 q: LowState payload 4+80, LowCmd payload 4+24
    f32 = struct.Struct("<f")

    def on_cmd(sample) -> None:
        t = time.perf_counter_ns()
        p = sample.payload.to_bytes()
        if f32.unpack_from(p, q_offset)[0] == box["want"]:
            box["t"] = t
            got.set()

    session.declare_subscriber(opts.lowcmd_key, on_cmd)
    pub = session.declare_publisher(
        opts.lowstate_key, congestion_control=zenoh.CongestionControl.DROP, priority=zenoh.Priority.REAL_TIME, express=True
    )
    proc.start()
    st = LowState.go2()
    rtts: list[int] = []
    lost = 0
    try:
        if not ready.wait(30):
            raise RuntimeError(f"{mode} controller did not start")
        i = 0
        while len(rtts) < n:
            i += 1
            st.q[0] = float(i % 1_000_000)
            st.tick = i
            payload = st.encode()
            box["want"] = float(i % 1_000_000)
            got.clear()
            t0 = time.perf_counter_ns()
            pub.put(payload)
            if got.wait(0.5):
                if i > warmup:
                    rtts.append(box["t"] - t0)
            elif i > warmup:
                lost += 1
            time.sleep(0.0005)  # let the other side breathe; not part of the measurement
    finally:
        done.set()
        proc.join(10)
        if proc.is_alive():
            proc.kill()
        session.close()
    if lost:
        print(f"  ({mode}: {lost} timeouts)")
    return rtts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=2000, help="round trips per mode")
    ap.add_argument("--micro-n", type=int, default=5000, help="iterations per micro-benchmark")
    ap.add_argument("--modes", default="bare,codec,hal")
    args = ap.parse_args()
    micro(args.micro_n)
    results = {}
    for mode in args.modes.split(","):
        results[mode] = np.asarray(round_trip(mode, args.n, warmup=200), dtype=np.float64) / 1e3
    print(f"\nLowState (1180 B) -> command (812 B) round trip through zenoh on loopback, {args.n} samples (µs)")
    print("  mode       p50      p90      p99      max    added p50  added p99")
    base = results.get("bare")
    for mode, a in results.items():
        p50, p90, p99, mx = (float(np.percentile(a, q)) for q in (50, 90, 99, 100))
        add = "" if base is None or mode == "bare" else (
            f"  {p50 - np.percentile(base, 50):9.1f}  {p99 - np.percentile(base, 99):9.1f}")
        print(f"  {mode:<6} {p50:8.1f} {p90:8.1f} {p99:8.1f} {mx:8.1f}{add}")


if __name__ == "__main__":
    main()
