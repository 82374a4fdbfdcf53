"""Policy layouts: every shipped layout assembles what its framework documents, and ours is exactly the contract.

The expected vectors are written out here from each framework's formula (term order, scales, joint order as literal
index lists, gravity from the rotation matrix), not computed by the layout code under test.
"""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from unilegs.contract import (
    OBS_CLIP,
    TERM_SCALES,
    ActionMapping,
    ObservationHistory,
    ObservationLayout,
    observation_frame,
)
from unilegs.layout import (
    LayoutActionMapping,
    LayoutError,
    LayoutFile,
    LayoutObservation,
    PolicyLayout,
    available_layouts,
    load_layout,
    native_layout,
)
from unilegs.robot import available_robots, load_robot

GO2 = load_robot("go2")  # description order: FR, FL, RR, RL x hip, thigh, calf
# policy joint i is robot joint IDX[i], written out by hand from the joint names
LEG_MAJOR_FL_FR_RL_RR = [3, 4, 5, 0, 1, 2, 9, 10, 11, 6, 7, 8]  # legged_gym, mjlab: FL, FR, RL, RR x hip, thigh, calf
BY_TYPE_FL_FR_RL_RR = [3, 0, 9, 6, 4, 1, 10, 7, 5, 2, 11, 8]  # Isaac Lab: hips, thighs, calves; each FL, FR, RL, RR


def gravity_by_matrix(quat):
    """R(q)^T (0, 0, -1) with R written out from the unit quaternion (w, x, y, z)."""
    w, x, y, z = quat
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    return r.T @ np.array([0.0, 0.0, -1.0])


def a_state(rng, n=12):
    quat = np.array([0.95, 0.1, -0.2, 0.15]) + rng.normal(0, 0.05, 4)
    return SimpleNamespace(
        gyro=rng.normal(0, 1, 3),
        quat=quat / np.linalg.norm(quat),
        q=rng.normal(0, 0.5, n),
        dq=rng.normal(0, 3, n),
        base_lin_vel=rng.normal(0, 0.5, 3),
    )


def assemble(layout, states, commands, actions):
    """Run the runtime's assembler over a sequence of states (the first resets the history, the rest push)."""
    obs = LayoutObservation(layout)
    obs.restart()
    for k, (s, c, a) in enumerate(zip(states, commands, actions, strict=True)):
        frame = obs.frame(s, c, a)
        (obs.reset if k == 0 else obs.push)(frame[None])
    return obs.flat()[0]


def inputs(seed, steps=1):
    rng = np.random.default_rng(seed)
    return (
        [a_state(rng) for _ in range(steps)],
        [rng.uniform(-1, 1, 3) for _ in range(steps)],
        [rng.uniform(-2, 2, 12) for _ in range(steps)],
    )


def test_every_shipped_layout_resolves_for_go2_and_round_trips_through_metadata():
    # every shipped layout has its own equivalence test below: a new file must come with one
    assert set(available_layouts()) == {"unilegs", "legged_gym_go2", "isaaclab_velocity_go2", "mjlab_velocity_go2"}
    for name in available_layouts():
        layout = load_layout(name).resolve(GO2)
        back = PolicyLayout.from_dict(json.loads(layout.to_json())).bind(GO2)
        assert back.to_json() == layout.to_json() and np.array_equal(back.robot_index, layout.robot_index)
        assert layout.sources, f"{name} cites no source"


def test_legged_gym_go2():
    layout = load_layout("legged_gym_go2").resolve(GO2)
    states, cmds, acts = inputs(1)
    s, c, a = states[0], cmds[0], acts[0]
    i = LEG_MAJOR_FL_FR_RL_RR
    default = np.array([0.1, 0.8, -1.5, -0.1, 0.8, -1.5, 0.1, 1.0, -1.5, -0.1, 1.0, -1.5])  # go2.yaml default_angles
    want = np.concatenate(
        [
            s.base_lin_vel * 2.0,
            s.gyro * 0.25,
            gravity_by_matrix(s.quat),
            c * [2.0, 2.0, 0.25],
            (s.q[i] - default) * 1.0,
            s.dq[i] * 0.05,
            a,
        ]
    )
    want = np.clip(want, -100.0, 100.0)
    np.testing.assert_allclose(assemble(layout, states, cmds, acts), want.astype(np.float32), rtol=0, atol=1e-6)
    assert layout.size == 48 and layout.needs == {"base_lin_vel"}
    # actions: target = 0.25 a + default, in robot order by name; clip_actions = 100
    mapping = LayoutActionMapping(layout)
    targets = mapping.to_targets(np.array(a))
    for k, robot_joint in enumerate(i):
        assert targets[robot_joint] == pytest.approx(0.25 * a[k] + default[k])
    assert mapping.clip(np.full(12, 150.0))[0] == 100.0
    np.testing.assert_allclose(layout.to_robot(layout.kp), 20.0)


def test_isaaclab_velocity_go2_groups_joints_by_type():
    layout = load_layout("isaaclab_velocity_go2").resolve(GO2)
    states, cmds, acts = inputs(2)
    s, c, a = states[0], cmds[0], acts[0]
    i = BY_TYPE_FL_FR_RL_RR
    default = np.array([0.1, -0.1, 0.1, -0.1, 0.8, 0.8, 1.0, 1.0, -1.5, -1.5, -1.5, -1.5])  # UNITREE_GO2_CFG
    want = np.concatenate([s.base_lin_vel, s.gyro, gravity_by_matrix(s.quat), c, s.q[i] - default, s.dq[i], a])
    np.testing.assert_allclose(assemble(layout, states, cmds, acts), want.astype(np.float32), rtol=0, atol=1e-6)
    targets = LayoutActionMapping(layout).to_targets(np.array(a))
    assert targets[0] == pytest.approx(-0.1 + 0.25 * a[1])  # FR_hip is the policy's 2nd joint
    assert targets[2] == pytest.approx(-1.5 + 0.25 * a[9])  # FR_calf is its 10th
    np.testing.assert_allclose(layout.kp, 25.0)


def test_mjlab_velocity_go2_puts_the_command_last_and_reads_no_linear_velocity():
    layout = load_layout("mjlab_velocity_go2").resolve(GO2)
    states, cmds, acts = inputs(3)
    s, c, a = states[0], cmds[0], acts[0]
    del s.base_lin_vel  # a backend without it: this layout must not read it
    i = LEG_MAJOR_FL_FR_RL_RR
    default = np.array([-0.1, 0.9, -1.8, 0.1, 0.9, -1.8, -0.1, 0.9, -1.8, 0.1, 0.9, -1.8])  # go2_constants INIT_STATE
    want = np.concatenate([s.gyro, gravity_by_matrix(s.quat), s.q[i] - default, s.dq[i], a, c])
    np.testing.assert_allclose(assemble(layout, states, cmds, acts), want.astype(np.float32), rtol=0, atol=1e-6)
    assert layout.size == 45 and not layout.needs
    kp_hip = 0.000111842 * 36 * (20 * np.pi) ** 2  # reflected inertia x (10 Hz)^2, go2_constants.py
    assert layout.kp[0] == pytest.approx(kp_hip, rel=1e-5)
    assert layout.action_scale[2] == pytest.approx(0.25 * 45.43 / (0.000111842 * 81 * (20 * np.pi) ** 2), rel=1e-5)


def test_unilegs_layout_five_frames_oldest_first():
    layout = load_layout("unilegs").resolve(GO2)
    states, cmds, acts = inputs(4, steps=7)
    acts = [np.clip(a, -1, 1) for a in acts]
    scale = np.concatenate([[0.25] * 3, [1.0] * 3, [2.0, 2.0, 0.25], [1.0] * 12, [0.05] * 12, [1.0] * 12])
    frames = [
        np.clip(
            np.concatenate([s.gyro, gravity_by_matrix(s.quat), c, s.q - GO2.default_pose, s.dq, a]) * scale, -100, 100
        )
        for s, c, a in zip(states, cmds, acts, strict=True)
    ]
    want = np.concatenate(frames[-5:])  # the last five, oldest first
    np.testing.assert_allclose(assemble(layout, states, cmds, acts), want.astype(np.float32), rtol=0, atol=1e-6)


@pytest.mark.parametrize("robot", available_robots())
def test_our_layout_is_exactly_the_contract(robot):
    """Same numbers as the contract, and bit-identical frames, history and action mapping for random states."""
    desc = load_robot(robot)
    layout = native_layout(desc)
    n = desc.num_joints
    contract = ObservationLayout(n)
    assert layout.terms == contract.terms and layout.history == contract.history and layout.obs_clip == OBS_CLIP
    assert layout.stacking == "per_frame" and layout.order == "oldest_first" and layout.action_clip == 1.0
    for (name, size), scale in zip(layout.terms, layout.scales, strict=True):
        assert np.array_equal(scale, np.broadcast_to(TERM_SCALES[name], (size,)))
    assert np.array_equal(layout.kp, np.full(n, desc.kp)) and np.array_equal(layout.kd, np.full(n, desc.kd))
    rng = np.random.default_rng(7)
    ours, theirs = LayoutObservation(layout), ObservationHistory(1, contract)
    mapping, reference = LayoutActionMapping(layout), ActionMapping.from_robot(desc)
    for k in range(8):
        s, c, a = a_state(rng, n), rng.uniform(-1, 1, 3), rng.uniform(-1.5, 1.5, n)
        frame = ours.frame(s, c, a)
        want = observation_frame(s.gyro, s.quat, c, s.q, s.dq, a, desc.default_pose)
        assert np.array_equal(frame, want)
        (ours.reset if k == 0 else ours.push)(frame[None])
        (theirs.reset if k == 0 else theirs.push)(want[None])
        assert np.array_equal(ours.flat(), theirs.flat())
        assert np.array_equal(mapping.to_targets(a), reference.to_targets(a))
        assert np.array_equal(mapping.to_action(s.q), reference.to_action(s.q))
        assert np.array_equal(mapping.clip(a), np.clip(a, -1.0, 1.0))


def tiny_layout(**over):
    raw = {
        "name": "tiny",
        "control_hz": 50.0,
        "gait_period": 0.5,
        "history": {"length": 3, "stacking": "per_term", "order": "newest_first"},
        "terms": [{"name": "base_ang_vel", "scale": 0.5, "clip": [-1.0, 1.0]}, {"name": "gait_phase"}],
        "joints": {"names": "robot", "default_pose": "robot"},
        "action": {"mapping": "default_scale", "scale": 0.5},
        "gains": {"kp": 10.0, "kd": 0.2},
    }
    raw.update(over)
    return LayoutFile(raw).resolve(GO2)


def test_per_term_newest_first_history_with_raw_clip_and_gait_phase():
    layout = tiny_layout()
    rng = np.random.default_rng(5)
    states = [a_state(rng) for _ in range(4)]
    got = assemble(layout, states, [np.zeros(3)] * 4, [np.zeros(12)] * 4)
    gyro = [np.clip(s.gyro, -1, 1) * 0.5 for s in states]  # clip the raw value, then scale (Isaac Lab order)
    phase = [np.array([np.sin(2 * np.pi * k * 0.02 / 0.5), np.cos(2 * np.pi * k * 0.02 / 0.5)]) for k in range(4)]
    # per term, newest first: gyro(t3), gyro(t2), gyro(t1), phase(t3), phase(t2), phase(t1)
    want = np.concatenate([gyro[3], gyro[2], gyro[1], phase[3], phase[2], phase[1]])
    np.testing.assert_allclose(got, want.astype(np.float32), rtol=0, atol=1e-6)


def test_history_after_reset_repeats_the_first_frame():
    layout = tiny_layout(history={"length": 3, "stacking": "per_frame", "order": "oldest_first"})
    rng = np.random.default_rng(6)
    s = a_state(rng)
    got = assemble(layout, [s], [np.zeros(3)], [np.zeros(12)])
    frame = np.concatenate([np.clip(s.gyro, -1, 1) * 0.5, [0.0, 1.0]])
    np.testing.assert_allclose(got, np.tile(frame, 3).astype(np.float32), rtol=0, atol=1e-6)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"joints": {"names": ["FL_hip"] + list(GO2.joint_names[1:]), "default_pose": 0.0}}, "not in robot go2"),
        ({"joints": {"names": list(GO2.joint_names[:11]), "default_pose": 0.0}}, "not driven by the policy"),
        ({"terms": [{"name": "height_scan"}]}, "not a known term"),
        ({"terms": [{"name": "command", "scale": [1.0, 2.0]}]}, "terms[0].scale"),
        ({"history": {"length": 2, "order": "sideways"}}, "order 'sideways'"),
        ({"joints": {"names": list(GO2.joint_names[::-1]), "default_pose": "robot"}}, "needs joints.names"),
        ({"gait_period": None}, "gait_period"),
        ({"terms": [{"name": "command", "clp": [-1.0, 1.0]}]}, "unknown key(s) ['clp'] in terms[0]"),
        ({"history": 3}, "history must be a table"),
        ({"terms": [{"name": "command", "clip": 5.0}]}, "malformed layout"),
    ],
)
def test_bad_layouts_are_refused_naming_the_field(change, message):
    with pytest.raises(LayoutError) as err:
        tiny_layout(**change)
    assert message in str(err.value) and "\n" not in str(err.value)
