"""What-ifs on Menagerie's Go2: one model field changed at a time, the policy through the runtime (lockstep), one
command, 10 s of WALK after PASSIVE + STAND (as benchmarks/runtime_rollout.py).

    MENAGERIE_ROOT=../shared/menagerie python benchmarks/results/session10_yaw/whatif_menagerie.py \
        configs/policies/student_go2.onnx 0,0,0.8 base condim3 imp1 d01 fl01

base: the model as loaded; condim3: feet condim 3 instead of 6 (no torsional / rolling friction); imp1: impratio 1
instead of 100; d01: leg-joint damping 0.1 instead of 2; fl01: leg-joint frictionloss 0.1 instead of 0.2.
"""

import sys

sys.path.insert(0, "benchmarks")
from runtime_rollout import VelocityProbe  # noqa: E402

from unilegs.hal.sim import SimHal  # noqa: E402
from unilegs.robot import load_robot  # noqa: E402
from unilegs.runtime.loop import ControlLoop, LoopConfig  # noqa: E402
from unilegs.runtime.operator import FixedCommand  # noqa: E402
from unilegs.runtime.policy import OnnxPolicy  # noqa: E402
from unilegs.runtime.safety import SafetyConfig  # noqa: E402

desc = load_robot("go2")
policy = OnnxPolicy.load(sys.argv[1], desc)
cmd = tuple(float(v) for v in sys.argv[2].split(","))
for what in sys.argv[3:]:
    hal = SimHal(desc, model="menagerie")
    m = hal.robot.model
    feet = [i for i in range(m.ngeom) if m.geom_condim[i] == 6]
    if "condim3" in what:
        m.geom_condim[feet] = 3
    if "imp1" in what:
        m.opt.impratio = 1.0
    if "d01" in what:
        m.dof_damping[hal.robot.vadr] = 0.1
    if "fl01" in what:
        m.dof_frictionloss[hal.robot.vadr] = 0.1
    hal.open()
    cfg = LoopConfig(duration_s=13.5, passive_s=1.0, stand_s=2.0, walk_after_s=0.5, safety=SafetyConfig())
    probe = VelocityProbe(hal)
    loop = ControlLoop(hal, desc, policy, FixedCommand(cmd), hal.clock, cfg, recorder=probe, log=lambda *_: None)
    loop.run()
    vx, vy, wz, low = probe.walk_means()
    print(f"{what:14s} cmd {cmd}: vx {vx:+.3f} vy {vy:+.3f} wz {wz:+.3f} lowest trunk {low:.3f} fault {loop.fault}")
    hal.close()
