"""The observation/action contract: history order, action mapping, gravity, metadata."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from unilegs.contract import (
    ActionMapping,
    ContractError,
    ObservationHistory,
    ObservationLayout,
    check_policy_metadata,
    contract_metadata,
    initial_action,
    observation_frame,
    parse_metadata,
    projected_gravity,
)
from unilegs.robot import load_robot


class TestHistory:
    def test_reset_fills_every_slot_with_the_first_frame(self):
        layout = ObservationLayout(num_joints=2)
        h = ObservationHistory(3, layout)
        frame = np.arange(3 * layout.frame_size, dtype=np.float32).reshape(3, -1)
        h.reset(frame)
        for k in range(layout.history):
            np.testing.assert_array_equal(h.buffer[:, k], frame)

    def test_frames_are_oldest_first(self):
        layout = ObservationLayout(num_joints=1)
        h = ObservationHistory(1, layout)
        h.reset(np.full((1, layout.frame_size), 0.0))
        for t in range(1, 8):
            h.push(np.full((1, layout.frame_size), float(t)))
        flat = h.flat()[0].reshape(layout.history, layout.frame_size)
        assert flat[:, 0].tolist() == [3.0, 4.0, 5.0, 6.0, 7.0]  # newest last

    def test_reset_of_some_envs_leaves_the_others(self):
        layout = ObservationLayout(num_joints=1)
        h = ObservationHistory(2, layout)
        h.reset(np.ones((2, layout.frame_size)))
        h.reset(np.full((1, layout.frame_size), 5.0), ids=np.array([1]))
        assert np.all(h.buffer[0] == 1.0) and np.all(h.buffer[1] == 5.0)

    def test_layout_sizes(self):
        layout = ObservationLayout(num_joints=12)
        assert layout.frame_size == 9 + 36 and layout.size == 5 * 45
        s = layout.slices()
        assert s["projected_gravity"] == slice(3, 6) and s["prev_action"] == slice(33, 45)


class TestFrame:
    def test_terms_scales_and_order(self, go2):
        n = go2.num_joints
        q = go2.default_pose + 0.1
        frame = observation_frame(
            np.array([1.0, 2.0, 3.0]),
            np.array([1.0, 0, 0, 0]),
            np.array([0.5, -0.2, 1.0]),
            q,
            np.full(n, 2.0),
            np.full(n, -0.5),
            go2.default_pose,
        )
        s = ObservationLayout(n).slices()
        np.testing.assert_allclose(frame[s["base_ang_vel"]], [0.25, 0.5, 0.75])
        np.testing.assert_allclose(frame[s["projected_gravity"]], [0, 0, -1], atol=1e-12)
        np.testing.assert_allclose(frame[s["command"]], [1.0, -0.4, 0.25])
        np.testing.assert_allclose(frame[s["joint_pos"]], 0.1)
        np.testing.assert_allclose(frame[s["joint_vel"]], 0.1)
        np.testing.assert_allclose(frame[s["prev_action"]], -0.5)

    def test_clipping(self, go2):
        n = go2.num_joints
        frame = observation_frame(
            np.zeros(3),
            np.array([1.0, 0, 0, 0]),
            np.zeros(3),
            go2.default_pose,
            np.full(n, 1e6),
            np.zeros(n),
            go2.default_pose,
        )
        assert frame.max() == 100.0

    def test_projected_gravity_matches_mujoco_rotation(self):
        rng = np.random.default_rng(0)
        for _ in range(20):
            quat = rng.normal(size=4)
            quat /= np.linalg.norm(quat)
            mat = np.zeros(9)
            mujoco.mju_quat2Mat(mat, quat)
            np.testing.assert_allclose(projected_gravity(quat), mat.reshape(3, 3).T @ [0, 0, -1], atol=1e-12)


class TestActionMapping:
    def test_maps_the_unit_box_onto_the_action_range(self, go2):
        m = ActionMapping.from_robot(go2)
        lo = np.array([j.action_lower for j in go2.joints])
        hi = np.array([j.action_upper for j in go2.joints])
        np.testing.assert_allclose(m.to_targets(-np.ones(12)), lo)
        np.testing.assert_allclose(m.to_targets(np.ones(12)), hi)
        np.testing.assert_allclose(m.to_targets(np.zeros(12)), 0.5 * (lo + hi))

    def test_clips_actions_outside_the_box(self, go2):
        m = ActionMapping.from_robot(go2)
        np.testing.assert_allclose(m.to_targets(np.full(12, 7.0)), m.to_targets(np.ones(12)))

    def test_inverse_and_initial_action(self, go2):
        m = ActionMapping.from_robot(go2)
        a0 = initial_action(go2)
        np.testing.assert_allclose(m.to_targets(a0), go2.default_pose)
        assert np.all(np.abs(a0) <= 1)


class TestMetadata:
    def test_round_trip_accepts_the_same_robot(self, go2):
        meta = parse_metadata(contract_metadata(go2))
        check_policy_metadata(meta, go2)
        assert meta["joint_names"][0] == "FR_hip_joint" and meta["history"] == 5

    def test_values_keep_full_precision(self, go2):
        meta = contract_metadata(go2)
        assert json.loads(meta["unilegs.default_pose"]) == go2.default_pose.tolist()

    def test_other_robot_is_refused_with_every_mismatch_named(self, go2):
        meta = parse_metadata(contract_metadata(load_robot("a1")))
        with pytest.raises(ContractError) as e:
            check_policy_metadata(meta, go2)
        assert "robot: policy has 'a1'" in str(e.value) and "action_range" in str(e.value)

    def test_changed_gain_or_joint_order_is_refused(self, go2):
        meta = parse_metadata(contract_metadata(go2))
        meta["kp"] = 25.0
        meta["joint_names"] = list(reversed(meta["joint_names"]))
        with pytest.raises(ContractError, match="joint_names") as e:
            check_policy_metadata(meta, go2)
        assert "kp" in str(e.value)

    def test_no_contract_is_refused(self):
        with pytest.raises(ContractError, match="no UniLegs contract"):
            parse_metadata({"other": "1"})


def test_projected_gravity_of_one_state_is_bit_identical_to_the_batch():
    """The runtime's single-state path (Python floats) and training's batched path give the same bits."""
    rng = np.random.default_rng(3)
    quats = rng.normal(size=(64, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    batch = projected_gravity(quats)
    for q, g in zip(quats, batch, strict=True):
        assert np.array_equal(projected_gravity(q), g)
