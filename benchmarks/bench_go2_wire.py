"""Go2 wire cost: codec micro-benchmarks, and state -> command latency through zenoh on loopback.

    python benchmarks/bench_go2_wire.py [--n 2000] [--modes bare,codec,hal]

1. Per message (median / p99 µs): SDK CRC of a LowCmd, LowCmd fill + encode + CRC (fresh and reused buffer),
   LowState decode + CRC check + the arrays a HAL reads.
2. Round trip, two processes. This process plays the robot: it publishes a 1180-byte LowState (timestamp taken
   after encoding, right before ``put``) and waits for the 812-byte command that answers it. The other process is:
   * ``bare``:  a zenoh echo: the first 812 bytes of the received payload are put back (the zenoh floor);
   * ``codec``: decode + validate the LowState, build and encode a LowCmd (CRC) from it, put it;
   * ``hal``:   a real ``Go2Hal`` (500 Hz republish thread running) whose LowState callback, after its own decode,
     calls ``read()`` and ``write()`` (what a policy loop triggered by fresh state would do, minus the policy).
   The reply is matched by a sequence number carried in motor 0's q, so HAL republishes are not counted.
   "Added" = percentile(mode) - percentile(bare). The round trip on a shared 2-core machine is dominated by
   scheduler jitter (p99 varies by ms between runs), so the controller also times its own callback, from entry to
   ``put()`` returned: that difference to ``bare`` is the deterministic cost of our stack.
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
        m = s.motor_floats[idx]
        imu = s.imu_floats.astype(np.float64)
        return m[:, 1].astype(np.float64), m[:, 2].astype(np.float64), m[:, 4].astype(np.float64), imu[:4], imu[4:10]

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


def fast_publisher(session, key: str):
    """The publisher settings Go2Hal uses for commands: no batching, real-time priority, drop rather than block."""
    import zenoh

    return session.declare_publisher(
        key, congestion_control=zenoh.CongestionControl.DROP, priority=zenoh.Priority.REAL_TIME, express=True
    )


PAUSE_S = 0.0005


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def controller(mode: str, port: int, ready, done, result_q, cmd_rate_hz: float = 500.0) -> None:
    import zenoh

    from unilegs.hal.base import JointCommand
    from unilegs.hal.go2.backend import Go2Hal
    from unilegs.hal.go2.transport import ZenohOptions, open_session

    zenoh.init_log_from_env_or("error")
    opts = ZenohOptions(port=port)
    clock = time.perf_counter_ns
    spent: list[int] = []  # ns from callback entry to put() returned: the controller-side cost
    segments: list[tuple[int, int, int]] = []  # hal mode: (_on_state, read, write) ns
    if mode == "hal":
        n = 12
        kp, kd, z = np.full(n, 20.0), np.full(n, 0.5), np.zeros(n)

        class LoopHal(Go2Hal):
            """Runs the policy step (read -> write) right after the HAL's own decode, in the same callback."""

            def _on_state(self, sample) -> None:
                t0 = clock()
                super()._on_state(sample)
                if self.lifecycle.value == "active":
                    t1 = clock()
                    s = self.read()
                    t2 = clock()
                    self.write(JointCommand(q=s.q, dq=z, kp=kp, kd=kd, tau_ff=z))
                    t3 = clock()
                    spent.append(t3 - t0)
                    segments.append((t1 - t0, t2 - t1, t3 - t2))

        hal = LoopHal(GO2_MOTOR_NAMES, opts, cmd_rate_hz=cmd_rate_hz, command_timeout_s=None, state_timeout_s=1.0)
        hal.open()
        hal.enable()
        ready.set()
        done.wait()
        hal.close()
        seg = np.asarray(segments[-2000:], dtype=np.float64) / 1e3
        print(
            "  hal callback segments (µs, p50 / p99): "
            + ", ".join(
                f"{name} {np.percentile(seg[:, i], 50):.1f} / {np.percentile(seg[:, i], 99):.1f}"
                for i, name in enumerate(("_on_state (decode)", "read", "write (encode + put)"))
            ),
            flush=True,
        )
        result_q.put(spent)
        return
    session = open_session(opts)
    pub = fast_publisher(session, opts.lowcmd_key)
    cmd = LowCmd.go2()
    cmd.kp[:12], cmd.kd[:12] = 20.0, 0.5

    if mode == "bare":

        def on_state(sample) -> None:
            t0 = clock()
            pub.put(sample.payload.to_bytes()[:812])
            spent.append(clock() - t0)

    else:

        def on_state(sample) -> None:
            t0 = clock()
            st = LowState.decode(sample.payload.to_bytes())
            cmd.q[:12] = st.q[:12]
            pub.put(cmd.encode())
            spent.append(clock() - t0)

    session.declare_subscriber(opts.lowstate_key, on_state)
    ready.set()
    done.wait()
    session.close()
    result_q.put(spent)


def round_trip(mode: str, n: int, warmup: int, cmd_rate_hz: float = 500.0) -> tuple[list[int], list[int]]:
    """(round-trip ns as seen by the robot, controller callback ns), after ``warmup`` round trips."""
    import zenoh

    from unilegs.hal.go2.transport import ZenohOptions, open_session

    zenoh.init_log_from_env_or("error")
    port = free_port()
    opts = ZenohOptions(serve=True, port=port)
    session = open_session(opts)
    ctx = mp.get_context("spawn")
    ready, done, result_q = ctx.Event(), ctx.Event(), ctx.Queue()
    proc = ctx.Process(target=controller, args=(mode, port, ready, done, result_q, cmd_rate_hz), daemon=True)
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
    pub = fast_publisher(session, opts.lowstate_key)
    proc.start()
    st = LowState.go2()
    rtts: list[int] = []
    lost = 0
    try:
        end, t_start = time.monotonic() + 30, time.monotonic()

        def stamp() -> None:
            # the robot's ms clock, as on a Go2: Go2Hal's link supervision maps it onto its own clock (a frame
            # counter, or a tick that stands still while we wait, reads as a late link: the HAL damps)
            st.tick = max(st.tick + 1, int((time.monotonic() - t_start) * 1e3))

        while not ready.wait(0.005):  # publish meanwhile: Go2Hal.open() waits for a first LowState
            stamp()
            pub.put(st.encode())
            if time.monotonic() > end or not proc.is_alive():
                raise RuntimeError(f"{mode} controller did not start")
        i = 0
        while len(rtts) < n:
            i += 1
            st.q[0] = float(i % 1_000_000)
            stamp()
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
            time.sleep(PAUSE_S)  # between round trips; not part of the measurement
        done.set()
        spent = result_q.get(timeout=20)[-n:]
    finally:
        done.set()
        proc.join(10)
        if proc.is_alive():
            proc.kill()
        session.close()
    if lost:
        print(f"  ({mode}: {lost} timeouts)")
    return rtts, spent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=2000, help="round trips per mode")
    ap.add_argument("--micro-n", type=int, default=5000, help="iterations per micro-benchmark")
    ap.add_argument("--modes", default="bare,codec,hal")
    ap.add_argument("--cmd-rate-hz", type=float, default=500.0, help="Go2Hal republish rate in the hal mode")
    args = ap.parse_args()
    micro(args.micro_n)
    rtt, cb = {}, {}
    for mode in args.modes.split(","):
        r, c = round_trip(mode, args.n, warmup=200, cmd_rate_hz=args.cmd_rate_hz)
        rtt[mode], cb[mode] = np.asarray(r, dtype=np.float64) / 1e3, np.asarray(c, dtype=np.float64) / 1e3
    pct = (50, 90, 99)

    def table(title: str, data: dict) -> None:
        print(f"\n{title}")
        print("  mode       p50      p90      p99      max   added p50  added p99 (vs bare)")
        base = data.get("bare")
        for mode, a in data.items():
            p = [float(np.percentile(a, q)) for q in pct]
            add = ""
            if base is not None and mode != "bare":
                add = f"  {p[0] - np.percentile(base, 50):9.1f}  {p[2] - np.percentile(base, 99):9.1f}"
            print(f"  {mode:<6} {p[0]:8.1f} {p[1]:8.1f} {p[2]:8.1f} {a.max():8.1f}{add}")

    title = f"LowState (1180 B) -> command (812 B) round trip, zenoh loopback, two processes, {args.n} samples (µs)"
    table(title, rtt)
    table("controller side only: callback entry -> put() returned (µs); the deterministic part of what we add", cb)


if __name__ == "__main__":
    main()
