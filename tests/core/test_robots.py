"""The shipped robot descriptions: they load, build, and stand; the loader names the bad field of a broken one."""

from __future__ import annotations

import copy
import tomllib
from importlib import resources

import mujoco
import numpy as np
import pytest

from unilegs.mjcf import build_model, home_qpos
from unilegs.robot import ROBOTS_PACKAGE, DescriptionError, available_robots, load_robot, parse_robot

SHIPPED = ["a1", "aliengo", "anymal", "go2", "hexapod", "octopod"]
LEGS = {"a1": 4, "aliengo": 4, "anymal": 4, "go2": 4, "hexapod": 6, "octopod": 8}

STAND_SECONDS = 5.0
HEIGHT_TOLERANCE = 0.15  # relative to stand.base_height
UPRIGHT_GZ = -0.95  # projected gravity z in the trunk frame; -1 is perfectly upright


def _raw(name: str) -> dict:
    path = resources.files(ROBOTS_PACKAGE).joinpath("robots", f"{name}.toml")
    return tomllib.loads(path.read_text())


def simulate_stand(name: str, kp: float | None = None, kd: float | None = None, seconds: float = STAND_SECONDS) -> dict:
    """Explicit PD towards the default pose at every physics step, from ``home_qpos``; the final state."""
    desc = load_robot(name)
    kp = desc.stand_kp if kp is None else kp
    kd = desc.stand_kd if kd is None else kd
    model = build_model(desc)
    data = mujoco.MjData(model)
    data.qpos[:] = home_qpos(desc, model)
    mujoco.mj_forward(model, data)
    qadr = np.array([model.joint(n).qposadr[0] for n in desc.joint_names])
    vadr = np.array([model.joint(n).dofadr[0] for n in desc.joint_names])
    acts = np.array([model.actuator(n).id for n in desc.joint_names])
    for _ in range(int(round(seconds * desc.physics_hz))):
        tau = kp * (desc.default_pose - data.qpos[qadr]) - kd * data.qvel[vadr]
        data.ctrl[acts] = np.clip(tau, -desc.torque_limit, desc.torque_limit)
        mujoco.mj_step(model, data)
    rot = data.xmat[model.body("base").id].reshape(3, 3)
    gravity_z = float((rot.T @ np.array([0.0, 0.0, -1.0]))[2])
    return {
        "height": float(data.qpos[2]),
        "gravity_z": gravity_z,
        "finite": bool(np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))),
        "base_height": desc.base_height,
    }


def stand_failures(result: dict) -> list[str]:
    """Why a simulated stand does not count as standing (empty when it does)."""
    problems = []
    if not result["finite"]:
        return ["state is not finite"]
    if abs(result["height"] - result["base_height"]) > HEIGHT_TOLERANCE * result["base_height"]:
        problems.append(
            f"height {result['height']:.3f} m is not within 15 % of base_height {result['base_height']:.3f} m"
        )
    if not result["gravity_z"] < UPRIGHT_GZ:
        problems.append(f"projected gravity z {result['gravity_z']:.3f} >= {UPRIGHT_GZ} (fallen)")
    return problems


# ---- the shipped descriptions ------------------------------------------------------------------------------------
def test_available_robots_are_exactly_the_six():
    assert available_robots() == sorted(SHIPPED)


@pytest.mark.parametrize("name", SHIPPED)
def test_description_loads_and_is_consistent(name):
    desc = load_robot(name)
    assert desc.name == name
    assert desc.sources, "every description cites its sources"
    assert desc.num_legs == LEGS[name]
    assert desc.num_joints == 3 * LEGS[name]
    assert len(set(desc.joint_names)) == desc.num_joints
    assert len(set(leg.name for leg in desc.legs)) == desc.num_legs
    q = desc.default_pose
    assert np.all(desc.joint_lower <= q) and np.all(q <= desc.joint_upper)
    a_lo, a_hi = desc.q_center - desc.q_range, desc.q_center + desc.q_range
    assert np.all(a_lo <= q) and np.all(q <= a_hi), "default pose must lie inside the action ranges"
    assert np.all(desc.joint_lower <= a_lo) and np.all(a_hi <= desc.joint_upper)
    assert np.all(desc.q_range > 0.1), "action ranges too narrow to walk"
    assert desc.control_decimation == 4
    # the paper's uniform gains, except the two heavy quadrupeds that cannot stand on them (see their files)
    expected = {"aliengo": (40.0, 1.0), "anymal": (80.0, 2.0)}.get(desc.name, (20.0, 0.5))
    assert (desc.kp, desc.kd) == expected
    assert desc.total_mass > 5.0


@pytest.mark.parametrize("name", SHIPPED)
def test_description_builds(name):
    desc = load_robot(name)
    model = build_model(desc)
    assert model.nu == desc.num_joints
    assert model.nq == 7 + desc.num_joints
    assert model.opt.timestep == pytest.approx(1.0 / desc.physics_hz)
    assert float(model.body_subtreemass[model.body("base").id]) == pytest.approx(desc.total_mass, rel=1e-6)
    for j in desc.joints:
        mj = model.joint(j.name)
        assert mj.range == pytest.approx([j.lower, j.upper])
        assert model.actuator(j.name).ctrlrange == pytest.approx([-j.torque_limit, j.torque_limit])
    for foot in desc.foot_names:
        model.site(foot)  # raises KeyError if missing


@pytest.mark.parametrize("name", SHIPPED)
def test_description_holds_a_stand(name):
    result = simulate_stand(name)
    assert stand_failures(result) == [], f"{name}: {stand_failures(result)}"


def test_stand_check_detects_a_collapse():
    """The stand criteria can fail: with no joint stiffness the robot does not hold its height."""
    result = simulate_stand("a1", kp=0.0, kd=0.5)
    assert stand_failures(result)


def test_right_legs_mirror_the_shared_hip_offset():
    desc = load_robot("a1")
    by_name = {leg.name: leg for leg in desc.legs}
    assert by_name["FL"].hip_to_thigh[1] > 0 > by_name["FR"].hip_to_thigh[1]
    assert by_name["FL"].hip_to_thigh[1] == -by_name["FR"].hip_to_thigh[1]


def test_anymal_x_configuration():
    desc = load_robot("anymal")
    by_name = {leg.name: leg for leg in desc.legs}
    for front, hind in (("LF", "LH"), ("RF", "RH")):
        assert by_name[front].hip_to_thigh[0] > 0 > by_name[hind].hip_to_thigh[0]
        f_hfe, f_kfe = by_name[front].joints[1].default, by_name[front].joints[2].default
        h_hfe, h_kfe = by_name[hind].joints[1].default, by_name[hind].joints[2].default
        assert f_hfe > 0 > f_kfe and h_hfe < 0 < h_kfe
    assert desc.joint_names[:3] == ("LF_HAA", "LF_HFE", "LF_KFE")


# ---- loader errors name the offending field ----------------------------------------------------------------------
def _error(raw: dict) -> str:
    with pytest.raises(DescriptionError) as info:
        parse_robot(raw)
    return str(info.value)


def test_unmodified_copy_parses():
    assert parse_robot(_raw("a1")).num_joints == 12


@pytest.mark.parametrize(
    "path, field",
    [
        (("trunk", "mass"), "trunk.mass"),
        (("stand", "base_height"), "stand.base_height"),
        (("joint_types", "calf", "torque_limit"), "joint_types.calf.torque_limit"),
        (("legs", 1, "default_pose"), "legs[1].default_pose"),
        (("legs", 3, "origin"), "legs[3].origin"),
        (("name",), "name"),
    ],
)
def test_missing_field_is_named(path, field):
    raw = copy.deepcopy(_raw("a1"))
    node = raw
    for key in path[:-1]:
        node = node[key]
    del node[path[-1]]
    msg = _error(raw)
    assert field in msg and "missing" in msg


@pytest.mark.parametrize(
    "path, value, field",
    [
        (("trunk", "mass"), "six", "trunk.mass"),
        (("trunk", "size"), [0.3, 0.1], "trunk.size"),
        (("leg", "thigh_length"), True, "leg.thigh_length"),
        (("joint_types", "hip", "range"), "wide", "joint_types.hip.range"),
        (("legs", 2, "default_pose"), [0.1, "0.8", -1.5], "legs[2].default_pose"),
        (("legs", 0, "name"), 7, "legs[0].name"),
        (("control", "kp"), "twenty", "control.kp"),
    ],
)
def test_wrong_typed_field_is_named(path, value, field):
    raw = copy.deepcopy(_raw("a1"))
    node = raw
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    assert field in _error(raw)


def test_default_pose_outside_range_is_named():
    raw = copy.deepcopy(_raw("a1"))
    raw["legs"][2]["default_pose"] = [-0.1, 1.0, -0.2]  # calf above its upper limit -0.916
    msg = _error(raw)
    assert "legs[2].default_pose" in msg and "calf" in msg


def test_default_pose_outside_per_leg_range_is_named():
    raw = copy.deepcopy(_raw("anymal"))
    raw["legs"][3]["default_pose"] = [0.0, -0.4, -1.1243]  # RH knee bent the front-leg way ...
    raw["legs"][3]["ranges"] = {"KFE": [0.0, 9.7443]}  # ... is outside a hind-only knee range
    assert "legs[3].default_pose" in _error(raw)


def test_action_range_outside_joint_range_is_named():
    raw = copy.deepcopy(_raw("a1"))
    raw["legs"][1]["action_ranges"] = {"calf": [-3.0, -1.0]}
    msg = _error(raw)
    assert "legs[1].action_ranges.calf" in msg

    raw = copy.deepcopy(_raw("a1"))
    raw["joint_types"]["hip"]["action_range"] = [-1.0, 0.5]
    assert "joint_types.hip.action_range" in _error(raw)


def test_action_range_reaching_into_the_runtime_margin_is_refused():
    """The runtime keeps targets JOINT_MARGIN clear of each limit; a policy range that reaches into it could never be
    followed there (A1's calf used to end at -0.95 against a limit of -0.916: 556 clamps in 10 s of walking)."""
    raw = copy.deepcopy(_raw("a1"))
    raw["joint_types"]["calf"]["action_range"] = [-2.4, -0.95]
    msg = _error(raw)
    assert "joint_types.calf.action_range" in msg and "margin" in msg
    raw["joint_types"]["calf"]["action_range"] = [-2.4, -0.97]  # inside: -0.916 - 0.05
    assert parse_robot(raw).num_joints == 12


def test_reversed_interval_is_named():
    raw = copy.deepcopy(_raw("a1"))
    raw["joint_types"]["thigh"]["range"] = [2.0, -1.0]
    assert "joint_types.thigh.range" in _error(raw)


def test_duplicate_joint_names_are_rejected():
    raw = copy.deepcopy(_raw("a1"))
    raw["legs"][1]["name"] = raw["legs"][0]["name"]
    assert "unique" in _error(raw)


def test_unknown_robot_name():
    with pytest.raises(DescriptionError) as info:
        load_robot("robodog")
    msg = str(info.value)
    assert "robodog" in msg and "go2" in msg
