"""Runtime loop benchmark: loop compute and period jitter of ``unilegs-run``'s control loop, real time.

    python benchmarks/bench_runtime.py                  # 30 s per policy at 50 Hz + a rate sweep
    python benchmarks/bench_runtime.py --seconds 600    # the 10-minute no-missed-deadline check
    python benchmarks/bench_runtime.py --warm-ms 0,2 --repeats 5 --seconds 10 --sweep-seconds 0   # rehearsal A/B
    python benchmarks/bench_runtime.py --wrapped --repeats 5 --seconds 10 --sweep-seconds 0     # wrapped vs native

For two policies exported to ONNX exactly as ``unilegs-export`` does (random weights: compute does not depend on them):
a small MLP ([256, 128, 64], a teacher-sized actor) and the paper-size Transformer student (d = 256, 8 heads,
3 layers, one token per joint). The loop runs the full WALK path (observation assembly, history, inference, action
mapping, safety limits, HAL write) against the MuJoCo sim HAL in real time, with its physics thread at 200 Hz in the
same process; then the same policies in lockstep (no physics thread), where compute is the runtime's own work.
``--warm-ms`` sets the loop's rehearsal before each deadline (``LoopConfig.warm_s``, default 2 ms); a list such as
``0,2`` with ``--repeats`` interleaves the runs, for an A/B on the same minutes of this shared machine.
``--wrapped`` swaps the two policies for three of one size (MLP [512, 256, 128], ELU: unitree_rl_gym's Go2 actor):
that MLP exported natively; the same network saved as TorchScript and put through ``unilegs-export --wrap`` with our
own layout (the wrapped path, same weights, same observation); and unitree_rl_gym's pre-trained Go2 policy wrapped
under its legged_gym layout (48 inputs, base_lin_vel, joints re-ordered by name), which really walks.
Tilt / joint-velocity / overrun faults are disabled here because a random policy makes the simulated robot
flail: the benchmark counts missed deadlines instead of stopping at the first one.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from unilegs.export.onnx_io import export_policy
from unilegs.hal.sim import SimHal
from unilegs.robot import load_robot
from unilegs.runtime.loop import ControlLoop, LoopConfig
from unilegs.runtime.operator import FixedCommand
from unilegs.runtime.policy import OnnxPolicy
from unilegs.runtime.safety import SafetyConfig
from unilegs.training.students import MLPTeacherPolicy, RobotPolicy, TransformerStudent, parameter_count

FOREIGN_GO2 = Path(__file__).resolve().parents[1] / "tests" / "data" / "unitree_rl_gym_go2" / "motion.pt"
WARMUP_TICKS = int(0.3 * 50)  # the first 0.3 s at 50 Hz (stand ramp, onnxruntime warm-up) are left out of the stats


def make_wrapped_policies(desc, folder: Path) -> dict[str, Path]:
    """A native export, the same network wrapped, and the real foreign policy wrapped (see the module docstring)."""
    from unilegs.contract import ObservationLayout
    from unilegs.export.wrap import wrap_policy

    torch.manual_seed(0)
    net = MLPTeacherPolicy(ObservationLayout(desc.num_joints).size, desc.num_joints, (512, 256, 128)).eval()
    out = {"native mlp [512,256,128]": folder / "native.onnx"}
    report = export_policy(net, desc, out["native mlp [512,256,128]"])
    print(f"exported native mlp [512,256,128]: {parameter_count(net):,} parameters; {report}")
    script = folder / "same_mlp.pt"
    torch.jit.save(torch.jit.script(net), str(script))
    for name, source, layout in (
        ("wrapped mlp [512,256,128]", script, "unilegs"),
        ("wrapped unitree_rl_gym go2", FOREIGN_GO2, "legged_gym_go2"),
    ):
        out[name] = folder / f"{name.split()[1]}.onnx"
        print(f"wrapped {name} ({layout}): {wrap_policy(source, layout, desc.name, out[name])}")
    return out


def inference_rows(desc, policies: dict[str, Path], repeats: int, calls: int = 2000) -> None:
    """The policy call alone (``OnnxPolicy.__call__``, what the tick runs), ``calls`` back to back per policy, the
    policies interleaved ``repeats`` times: medians of p50 / p99 in us."""
    loaded = {name: OnnxPolicy.load(path, desc) for name, path in policies.items()}
    rng = np.random.default_rng(0)
    got: dict[str, list[tuple[float, float]]] = {}
    for _ in range(max(repeats, 1)):
        for name, policy in loaded.items():
            obs = rng.normal(0, 0.5, policy.obs_size).astype(np.float32)
            t = np.empty(calls)
            for i in range(calls):
                t0 = time.perf_counter()
                policy(obs)
                t[i] = time.perf_counter() - t0
            got.setdefault(name, []).append((np.percentile(t, 50) * 1e6, np.percentile(t, 99) * 1e6))
    print(f"\npolicy call only, {calls} calls x {max(repeats, 1)} interleaved rounds, medians (us)\n")
    print("| policy | inputs | call p50 | call p99 |")
    print("|---|---|---|---|")
    for name, r in got.items():
        m = np.median(np.asarray(r), axis=0)
        print(f"| {name} | {loaded[name].obs_size} | {m[0]:.1f} | {m[1]:.1f} |", flush=True)


def make_policies(desc, folder: Path) -> dict[str, Path]:
    torch.manual_seed(0)
    from unilegs.contract import ObservationLayout

    size = ObservationLayout(desc.num_joints).size
    nets = {
        "mlp [256,128,64]": MLPTeacherPolicy(size, desc.num_joints),
        "transformer d256 h8 l3": RobotPolicy(TransformerStudent(), desc),
    }
    out = {}
    for name, net in nets.items():
        path = folder / (name.split()[0] + ".onnx")
        report = export_policy(net, desc, path)
        print(f"exported {name}: {parameter_count(net):,} parameters; {report}")
        out[name] = path
    return out


def run_loop(
    desc, policy_path: Path, seconds: float, rate: float, realtime: bool = True, warm_s: float = LoopConfig.warm_s
) -> ControlLoop:
    """``realtime=False``: lockstep sim, so physics runs between ticks on the loop's own thread (simulated time):
    the compute column is then the runtime's own work with nothing else running in the process."""
    policy = OnnxPolicy.load(policy_path, desc)
    # the widest settings SafetyConfig accepts: a benchmark measures timing, it should not end in DAMP
    safety = SafetyConfig(max_tilt_deg=90.0, velocity_fraction=10.0, overrun_s=10.0, stale_state_s=1.0)
    cfg = LoopConfig(
        rate_hz=rate, duration_s=seconds, passive_s=0.0, stand_s=0.2, walk_after_s=0.0, safety=safety, warm_s=warm_s
    )
    hal = SimHal(desc, realtime=realtime)
    hal.open()
    try:
        loop = ControlLoop(hal, desc, policy, FixedCommand((0.5, 0.0, 0.0)), hal.clock, cfg, log=lambda *_: None)
        loop.run()
    finally:
        hal.close()
    return loop


def steal_ms() -> float | None:
    """CPU time the hypervisor gave to others while this VM wanted it (all vCPUs, /proc/stat), in ms; None off Linux.

    A vCPU taken away for 50 ms wakes every thread on it 50 ms late, whatever the loop does: on this project's 2-core
    VM even a thread spinning on the clock saw 98 ms gaps while steal grew by 70 ms in 10 s.
    """
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()
        return int(fields[8]) * 1000.0 / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def bare_loop(seconds: float, rate: float) -> list[float]:
    """Lateness of an empty loop on the same clock: the machine's own noise floor, to read the other rows against."""
    from unilegs.runtime.clock import RealClock

    clock, late = RealClock(), []
    deadline = clock.now()
    for _ in range(int(seconds * rate)):
        deadline += 1.0 / rate
        clock.sleep_until(deadline)
        late.append(clock.now() - deadline)
    return late


def _steal_cell(before: float | None) -> str:
    after = steal_ms()
    return "n/a" if before is None or after is None else f"{after - before:.0f}"


def compute_and_jitter_ms(loop: ControlLoop, skip: int) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(loop.stats.compute[skip:]) * 1e3, np.asarray(loop.stats.late[skip:]) * 1e3


def percentiles(loop: ControlLoop, skip: int) -> tuple[float, float, float, int]:
    c, j = compute_and_jitter_ms(loop, skip)
    return float(np.percentile(c, 50)), float(np.percentile(c, 99)), float(np.percentile(j, 99)), loop.stats.missed


def row(name: str, loop: ControlLoop, skip: int, steal: str) -> str:
    st = loop.stats
    c, j = compute_and_jitter_ms(loop, skip)
    return (
        f"| {name} | {1 / loop.period:.0f} | {len(c)} | {np.percentile(c, 50):.3f} | {np.percentile(c, 99):.3f} | "
        f"{c.max():.3f} | {np.percentile(j, 50):.3f} | {np.percentile(j, 99):.3f} | {j.max():.3f} | {st.missed} "
        f"| {steal} |"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robot", default="go2")
    ap.add_argument("--seconds", type=float, default=30.0, help="run length per policy at 50 Hz")
    ap.add_argument("--sweep-seconds", type=float, default=5.0, help="run length per rate in the sweep (0: skip)")
    ap.add_argument("--only", choices=["mlp", "transformer"], help="benchmark one policy only")
    ap.add_argument(
        "--warm-ms",
        default=f"{LoopConfig.warm_s * 1e3:g}",
        help="the loop's rehearsal before each deadline (LoopConfig.warm_s) in ms, 0 = off; a list "
        "(0,2) runs each policy with each value in turn, for an A/B on the same minutes",
    )
    ap.add_argument("--repeats", type=int, default=1, help="repeat the real-time rows (interleaved); medians follow")
    ap.add_argument(
        "--wrapped",
        action="store_true",
        help="wrapped vs native policies of one size (MLP [512, 256, 128]) instead of the two defaults",
    )
    args = ap.parse_args()
    warms = [float(w) for w in args.warm_ms.split(",")]
    desc = load_robot(args.robot)
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        policies = (make_wrapped_policies if args.wrapped else make_policies)(desc, Path(tmp))
        if args.only:
            policies = {k: v for k, v in policies.items() if k.startswith(args.only)}
        if args.wrapped:
            inference_rows(desc, policies, args.repeats)
        print(f"\n{args.seconds:.0f} s at 50 Hz, robot {desc.name}, sim HAL in real time (ms)\n")
        print(
            "| policy | warm (ms) | Hz | ticks | compute p50 | compute p99 | compute max | jitter p50 | jitter p99 "
            "| jitter max | missed | VM steal (ms) |"
        )
        print("|---|---|---|---|---|---|---|---|---|---|---|---|")
        s0 = steal_ms()
        j = np.asarray(bare_loop(min(args.seconds, 30.0), 50.0)) * 1e3
        print(
            f"| (empty loop, no sim: machine noise floor) | - | 50 | {len(j)} | - | - | - | "
            f"{np.percentile(j, 50):.3f} | {np.percentile(j, 99):.3f} | {j.max():.3f} | {int(np.sum(j > 20.0))} | "
            f"{_steal_cell(s0)} |",
            flush=True,
        )
        rows: dict[tuple[str, float], list[tuple[float, ...]]] = {}
        for _ in range(args.repeats):
            for name, path in policies.items():
                for w in warms:
                    s0 = steal_ms()
                    loop = run_loop(desc, path, args.seconds, 50.0, warm_s=w * 1e-3)
                    print(row(f"{name} | {w:g}", loop, skip=WARMUP_TICKS, steal=_steal_cell(s0)), flush=True)
                    rows.setdefault((name, w), []).append(percentiles(loop, WARMUP_TICKS))
        if args.repeats > 1:
            print(f"\nmedian of the {args.repeats} runs above (ms)\n")
            print("| policy | warm (ms) | compute p50 | compute p99 | jitter p99 | missed (sum) |")
            print("|---|---|---|---|---|---|")
            for (name, w), r in rows.items():
                a = np.asarray(r)
                print(
                    f"| {name} | {w:g} | {np.median(a[:, 0]):.3f} | {np.median(a[:, 1]):.3f} | "
                    f"{np.median(a[:, 2]):.3f} | {int(a[:, 3].sum())} |"
                )
        print(
            "\ncompute only: lockstep sim (physics between ticks on the same thread, no physics thread competing for "
            "the GIL and the cores), same policies, same number of ticks (ms)\n"
        )
        print("| policy | ticks | compute p50 | compute p90 | compute p99 | compute max |")
        print("|---|---|---|---|---|---|")
        locked: dict[str, list[tuple[float, ...]]] = {}
        for _ in range(args.repeats):  # interleaved like the real-time rows
            for name, path in policies.items():
                loop = run_loop(desc, path, args.seconds, 50.0, realtime=False, warm_s=warms[-1] * 1e-3)
                c, _ = compute_and_jitter_ms(loop, WARMUP_TICKS)
                print(
                    f"| {name} | {len(c)} | {np.percentile(c, 50):.3f} | {np.percentile(c, 90):.3f} | "
                    f"{np.percentile(c, 99):.3f} | {c.max():.3f} |",
                    flush=True,
                )
                locked.setdefault(name, []).append(tuple(np.percentile(c, (50, 90, 99))))
        if args.repeats > 1:
            print(f"\nlockstep, median of the {args.repeats} runs above (ms)\n")
            print("| policy | compute p50 | compute p90 | compute p99 |")
            print("|---|---|---|---|")
            for name, r in locked.items():
                m = np.median(np.asarray(r), axis=0)
                print(f"| {name} | {m[0]:.3f} | {m[1]:.3f} | {m[2]:.3f} |")
        if args.sweep_seconds > 0:
            print(f"\nrate sweep, {args.sweep_seconds:.0f} s per rate: highest rate with no missed deadline")
            for name, path in policies.items():
                best = None
                for rate in (50, 100, 200, 333, 500, 1000):
                    loop = run_loop(desc, path, args.sweep_seconds, float(rate), warm_s=warms[-1] * 1e-3)
                    print(f"  {name}: {rate} Hz -> missed {loop.stats.missed} of {len(loop.stats.compute)}", flush=True)
                    if loop.stats.missed:
                        break
                    best = rate
                print(f"  {name}: highest rate held: {best} Hz")


if __name__ == "__main__":
    main()
