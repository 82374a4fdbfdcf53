"""Every safety limit acts and is counted; every watchdog ends in DAMP (with the HAL damping the motors)."""

from __future__ import annotations

import time

import numpy as np

from tests.runtime.helpers import StubPolicy, lockstep_loop
from unilegs.hal.base import Lifecycle, RobotState
from unilegs.hal.sim import SimHal
from unilegs.runtime.loop import ControlLoop, LoopConfig, Mode
from unilegs.runtime.operator import DAMP, FixedCommand, OperatorInput, StreamedCommand
from unilegs.runtime.safety import SafetyConfig, SafetyFilter


def hold_policy(desc):
    """Acts the default pose: a 'policy' that stands, so WALK is exercised without a trained network."""
    from unilegs.contract import initial_action

    a0 = initial_action(desc)
    return StubPolicy(desc, lambda obs, k: a0)


def run_walk(desc, policy, duration=3.0, **cfg):
    hal, loop, probe = lockstep_loop(
        desc, policy, duration=duration, passive_s=0.2, stand_s=0.5, walk_after_s=0.1, **cfg
    )
    try:
        loop.run()
    finally:
        hal.close()
    return hal, loop, probe


def assert_damped(hal, loop, kind):
    assert loop.mode is Mode.DAMP
    assert loop.fault is not None and loop.fault.kind == kind, loop.fault
    assert hal.robot.command.kp.max() == 0.0 and hal.robot.command.kd.min() > 0.0


class TestWatchdogs:
    def test_walk_without_faults_runs_the_policy(self, go2):
        policy = hold_policy(go2)
        hal, loop, _ = run_walk(go2, policy)
        assert loop.fault is None and policy.calls > 50
        assert [b for _, _, b in loop.stats.transitions] == ["STAND", "WALK", "DAMP"]  # DAMP = controlled stop

    def test_stale_state(self, go2):
        policy = hold_policy(go2)
        hal, loop, probe = lockstep_loop(go2, policy, duration=3.0, passive_s=0.2, stand_s=0.5, walk_after_s=0.1)
        original = hal._publish

        def freezing():
            if hal.robot.time > 1.5:
                hal.faults.freeze_state = True
            original()

        hal._publish = freezing
        loop.run()
        hal.close()
        assert_damped(hal, loop, "stale_state")
        t_fault = loop.stats.faults[0][0]
        assert 1.5 + loop.cfg.safety.stale_state_s <= t_fault <= 1.5 + loop.cfg.safety.stale_state_s + 0.05

    def test_nan_in_state(self, go2):
        hal, loop, _ = lockstep_loop(go2, hold_policy(go2), duration=3.0, passive_s=0.2, stand_s=0.5)
        original = hal._publish

        def poisoned():
            hal.faults.nan_state = hal.robot.time > 1.0
            original()

        hal._publish = poisoned
        loop.run()
        hal.close()
        assert_damped(hal, loop, "nan_state")

    def test_nan_from_policy(self, go2):
        policy = StubPolicy(go2, lambda obs, k: np.full(12, np.nan) if k > 20 else np.zeros(12))
        hal, loop, _ = run_walk(go2, policy)
        assert_damped(hal, loop, "nan_policy")
        assert policy.calls == 21  # no more inference after the fault

    def test_nan_from_an_onnx_policy(self, go2, tmp_path):
        import onnx
        from onnx import TensorProto, helper

        from unilegs.contract import ObservationLayout, contract_metadata
        from unilegs.runtime.policy import OnnxPolicy

        size = ObservationLayout(12).size
        graph = helper.make_graph(
            [
                helper.make_node("Slice", ["obs", "st", "en", "ax"], ["s"]),
                helper.make_node("Mul", ["s", "nan"], ["actions"]),
            ],
            "nan_policy",
            [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", size])],
            [helper.make_tensor_value_info("actions", TensorProto.FLOAT, ["batch", 12])],
            [
                helper.make_tensor("st", TensorProto.INT64, [1], [0]),
                helper.make_tensor("en", TensorProto.INT64, [1], [12]),
                helper.make_tensor("ax", TensorProto.INT64, [1], [1]),
                helper.make_tensor("nan", TensorProto.FLOAT, [], [np.nan]),
            ],
        )
        model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)])
        helper.set_model_props(model, contract_metadata(go2))
        path = tmp_path / "nan.onnx"
        onnx.save(model, path)
        hal, loop, _ = run_walk(go2, OnnxPolicy.load(path, go2))
        assert_damped(hal, loop, "nan_policy")

    def test_tilt(self, go2):
        policy = hold_policy(go2)
        hal, loop, probe = lockstep_loop(go2, policy, duration=4.0, passive_s=0.2, stand_s=0.5, walk_after_s=0.1)
        original = hal._publish

        def shove():  # a strong sideways push on the trunk after 1.5 s
            hal.robot.data.xfrc_applied[1, 1] = 400.0 if 1.5 < hal.robot.time < 1.8 else 0.0
            original()

        hal._publish = shove
        loop.run()
        hal.close()
        assert_damped(hal, loop, "tilt")

    def test_joint_velocity(self, go2):
        policy = StubPolicy(go2, lambda obs, k: np.where(k % 2, 1.0, -1.0) * np.ones(12))
        hal, loop, _ = run_walk(go2, policy, safety=SafetyConfig(velocity_fraction=0.3, max_target_step=2.0))
        assert_damped(hal, loop, "joint_velocity")

    def test_overrun_in_real_time(self, go2):
        def slow(obs, k):
            if k == 10:
                time.sleep(0.15)
            return np.zeros(12)

        hal = SimHal(go2, realtime=True)
        hal.open()
        cfg = LoopConfig(duration_s=3.0, passive_s=0.1, stand_s=0.3, walk_after_s=0.0, exit_after_damp_s=0.1)
        loop = ControlLoop(hal, go2, StubPolicy(go2, slow), FixedCommand(), None, cfg, log=lambda *_: None)
        loop.run()
        hal.close()
        assert loop.fault is not None and loop.fault.kind == "overrun"

    def test_operator_damp_from_passive(self, go2):
        class DampNow:
            def poll(self, now):
                return OperatorInput(events=[DAMP] if now > 0.3 else [])

        hal, loop, _ = lockstep_loop(go2, None, duration=1.0, operator=DampNow(), passive_s=5.0)
        loop.run()
        hal.close()
        assert_damped(hal, loop, "operator")
        assert hal.lifecycle is Lifecycle.FINALIZED

    def test_exception_in_a_tick_ends_in_damp(self, go2):
        def boom(obs, k):
            raise RuntimeError("inference failed")

        hal, loop, _ = run_walk(go2, StubPolicy(go2, boom))
        assert_damped(hal, loop, "exception")
        assert "inference failed" in loop.fault.detail


class TestLimits:
    def test_target_step_torque_and_range_limits_act_and_are_counted(self, go2):
        f = SafetyFilter(go2, SafetyConfig(max_target_step=0.1, joint_margin=0.05))
        q = go2.default_pose
        kp = np.full(12, 20.0)
        out = f.clamp_targets(q + 0.5, q, q, kp)
        np.testing.assert_allclose(out, q + 0.1)
        assert f.counts["target_step"] == 12

        f2 = SafetyFilter(go2, SafetyConfig(max_target_step=10.0))
        out = f2.clamp_targets(q + 3.0, q, q, kp)
        band = go2.torque_limit / 20.0
        assert np.all(out <= np.minimum(q + band, go2.joint_upper - 0.05) + 1e-12)
        assert f2.counts["torque_estimate"] > 0 and f2.counts["joint_range"] > 0
        assert np.all(out <= go2.joint_upper - 0.05 + 1e-12)

    def test_limits_count_in_a_run(self, go2):
        big = StubPolicy(go2, lambda obs, k: np.ones(12))
        hal, loop, probe = run_walk(
            go2, big, duration=1.5, safety=SafetyConfig(max_target_step=0.02, max_tilt_deg=89, velocity_fraction=10)
        )
        assert loop.safety.counts["target_step"] > 0
        logged = [d for _, kind, d in probe.events if kind == "limit"]
        assert logged and logged[0].startswith("target_step")  # every activation reaches the recording

    def test_check_state_passes_a_normal_state(self, go2):
        f = SafetyFilter(go2)
        s = RobotState(
            0.0, go2.default_pose, np.zeros(12), np.zeros(12), np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(3)
        )
        assert f.check_state(s, check_tilt=True) is None
        s.quat = np.array([np.cos(0.6), np.sin(0.6), 0, 0])  # 69 degrees of roll
        assert f.check_state(s, check_tilt=True).kind == "tilt"
        assert f.check_state(s, check_tilt=False) is None


def test_streamed_command_times_out_to_zero():
    src = StreamedCommand(timeout_s=0.5)
    assert not src.poll(0.0).velocity.any()
    src.set(np.array([0.5, 0.1, 0.2]), stamp=1.0)
    np.testing.assert_allclose(src.poll(1.2).velocity, [0.5, 0.1, 0.2])
    late = src.poll(1.6)
    assert not late.velocity.any() and late.command_timed_out


def test_damp_latches_and_write_is_ignored(go2):
    from unilegs.hal.base import JointCommand

    hal = SimHal(go2, realtime=False)
    hal.open()
    hal.enable()
    hal.damp()
    hal.write(
        JointCommand(q=go2.default_pose, dq=np.zeros(12), kp=np.full(12, 50.0), kd=np.ones(12), tau_ff=np.zeros(12))
    )
    assert hal.robot.command.kp.max() == 0.0
    hal.close()


def test_backend_damping_by_itself_ends_the_loop_in_damp(go2):
    """A HAL that damps on its own (its link watchdog, a motor fault) takes the loop to DAMP too."""
    hal, loop, _ = lockstep_loop(go2, hold_policy(go2), duration=3.0, passive_s=0.2, stand_s=0.5)

    class BackendFault:  # stands in for the backend's own watchdog thread
        def poll(self, now):
            if now > 1.2 and hal.lifecycle is Lifecycle.ACTIVE:
                hal.damp()
            return OperatorInput()

    loop.operator = BackendFault()
    loop.run()
    hal.close()
    assert_damped(hal, loop, "hal_damped")


def test_limit_targets_is_clamp_targets_without_counting(go2):
    f = SafetyFilter(go2, SafetyConfig(max_target_step=0.1))
    q, kp = go2.default_pose, np.full(12, 20.0)
    out, acted = f.limit_targets(q + 3.0, q, q, kp)
    assert acted and not f.counts and not f.acted  # nothing recorded
    np.testing.assert_array_equal(f.clamp_targets(q + 3.0, q, q, kp), out)
    assert f.acted == acted and dict(f.counts) == acted
