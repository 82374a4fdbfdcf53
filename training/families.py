"""Morphology families: procedurally varied variants of a robot description, and held-out ones that never train.

A variant is a new ``RobotDescription`` with the robot's legs, joints and topology (same names, order, axes, joint
ranges, torque limits), drawn from the ``[family]`` ranges of ``configs/training/base.toml``:

* link lengths: hip offset, thigh and calf, each x ``link_length`` (one factor per link kind, shared by the legs);
* trunk size x ``trunk_size`` per axis; the hips, CoM and IMU move with it, the hips x ``hip_position`` more;
* masses: trunk x ``trunk_mass``, leg links x ``leg_mass`` (thigh and calf also x their length factor); the trunk
  inertia follows its mass and size (box scaling), the link inertias follow from mass and length in the model builder;
* foot radius x ``foot_radius``; policy gains kp x ``kp``, kd x ``kd``;
* default standing pose: hip / thigh / calf + ``*_pose`` rad (hip mirrored left/right); each joint's action range
  moves with it, cut to the runtime's joint margin (``unilegs.robot.target_bounds``);
* the stand height follows from the pose: a kinematic estimate (feet on the ground at the default pose), refined by a
  short stand in simulation (``unilegs.stand.stand``, ``stand_seconds`` at the stand gains), offset by what the same
  stand measures on the robot itself against its description's ``base_height`` (so the robot's own parameters give
  back its own stand height exactly, and the short stand's bias cancels).

Every variant is written as a description document and read back by the description loader
(``unilegs.robot.parse_robot``), so it passes the loader's own checks; a draw the loader refuses, whose default pose
leaves its action range, or that does not stand upright, is redrawn (``MAX_TRIES`` per variant).

Held-out variants: ``held_out_count`` variants drawn from ``held_out_seed`` on a stream of their own
(``HELD_OUT_STREAM``); the training variants (``count``, from ``seed`` on ``TRAIN_STREAM``) skip any draw whose
``fingerprint`` equals a held-out one, so a held-out variant can never be trained on, whatever the seeds.
"""

from __future__ import annotations

import hashlib
import json
import math
import zlib
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from unilegs.mjcf import build_model, home_qpos
from unilegs.robot import DescriptionError, RobotDescription, parse_robot, target_bounds
from unilegs.stand import stand
from unilegs.training.presets import ConfigError

# factors (x the robot's value): [lo, hi] with 0 < lo <= 1 <= hi, so the robot itself is inside its family
FACTORS = ("link_length", "hip_position", "trunk_size", "trunk_mass", "leg_mass", "foot_radius", "kp", "kd")
# offsets of the default pose (rad): [lo, hi] with lo <= 0 <= hi, at most MAX_POSE_OFFSET in magnitude
POSES = ("hip_pose", "thigh_pose", "calf_pose")
MAX_FACTOR, MAX_POSE_OFFSET, MAX_COUNT = 3.0, 0.5, 100_000
TRAIN_STREAM, HELD_OUT_STREAM = 0, 1  # numpy SeedSequence entropy words: the two sets never share a random stream
MAX_TRIES = 20  # draws per variant before giving up (the ranges are then too wide for this robot)
MIN_STAND_FRAC = 0.5  # a variant whose measured stand is below this x its kinematic height has collapsed
MAX_STAND_SWAY = 0.03  # m of trunk height change over the stand's last half: it has not settled


@dataclass(frozen=True)
class FamilyConfig:
    """A validated ``[family]`` table."""

    enabled: bool
    count: int
    seed: int
    held_out_count: int
    held_out_seed: int
    stand_seconds: float
    ranges: tuple[tuple[str, float, float], ...]  # (key, lo, hi) for FACTORS + POSES

    def range(self, key: str) -> tuple[float, float]:
        return next((lo, hi) for k, lo, hi in self.ranges if k == key)


def family_config(table: dict | None) -> FamilyConfig:
    """Validate a ``[family]`` table (a config without one: the family is off). One-line ``ConfigError`` naming the
    key on a bad value; base.toml's values fill the keys a table leaves out."""
    from unilegs.training.presets import _read_toml

    defaults = _read_toml("base")["family"]
    t = {**defaults, **(table or {})}
    unknown = sorted(set(t) - set(defaults))
    if unknown:
        raise ConfigError(f"[family]: unknown key {unknown[0]!r}; valid keys: {', '.join(sorted(defaults))}")

    def integer(key: str, lo: int, hi: int) -> int:
        v = t[key]
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise ConfigError(f"[family] {key} = {v!r}: must be an integer in [{lo}, {hi}]")
        return v

    def interval(key: str, lo_max: float, hi_min: float, bound: float, what: str) -> tuple[str, float, float]:
        v = t[key]
        ok = isinstance(v, list) and len(v) == 2
        ok = ok and all(not isinstance(x, bool) and isinstance(x, int | float) and math.isfinite(x) for x in v)
        if not ok or not (-bound <= v[0] <= lo_max and hi_min <= v[1] <= bound) or (what == "factor" and v[0] <= 0):
            lo_txt = "0 <" if what == "factor" else f"{-bound:g} <="
            why = "a factor: the robot itself, 1, inside" if what == "factor" else "rad: the robot itself, 0, inside"
            raise ConfigError(
                f"[family] {key} = {v!r}: must be [lo, hi] with {lo_txt} lo <= {lo_max:g} <= hi <= {bound:g} ({why})"
            )
        return key, float(v[0]), float(v[1])

    if not isinstance(t["enabled"], bool):
        raise ConfigError(f"[family] enabled = {t['enabled']!r}: must be true or false")
    seconds = t["stand_seconds"]
    if isinstance(seconds, bool) or not isinstance(seconds, int | float) or not 0.2 <= seconds <= 10.0:
        raise ConfigError(f"[family] stand_seconds = {seconds!r}: must be a number in [0.2, 10] s")
    ranges = tuple(interval(k, 1.0, 1.0, MAX_FACTOR, "factor") for k in FACTORS)
    ranges += tuple(interval(k, 0.0, 0.0, MAX_POSE_OFFSET, "pose") for k in POSES)
    return FamilyConfig(
        enabled=t["enabled"],
        count=integer("count", 1, MAX_COUNT),
        seed=integer("seed", 0, 2**63 - 1),
        held_out_count=integer("held_out_count", 0, MAX_COUNT),
        held_out_seed=integer("held_out_seed", 0, 2**63 - 1),
        stand_seconds=float(seconds),
        ranges=ranges,
    )


# ---- descriptions as documents (what the loader reads) ---------------------------------------------------------------
def name_format(desc: RobotDescription) -> str:
    """The ``joint_name_format`` that gives the description's joint names (``{leg}_{joint}_joint``)."""
    j = desc.joints[0]
    fmt = j.name.replace(j.leg, "{leg}", 1).replace(j.kind, "{joint}", 1)
    if any(fmt.format(leg=k.leg, joint=k.kind) != k.name for k in desc.joints):
        raise DescriptionError(f"robot {desc.name}: no joint_name_format gives its joint names (first: {j.name})")
    return fmt


def document(desc: RobotDescription) -> dict[str, Any]:
    """The description as the TOML document the loader reads (every leg written out, no shared [leg] table)."""
    first = desc.legs[0].joints
    joint_types = {
        j.kind: {
            "axis": list(j.axis),
            "range": [j.lower, j.upper],
            "torque_limit": j.torque_limit,
            "velocity_limit": j.velocity_limit,
            "armature": j.armature,
            "damping": j.damping,
            "frictionloss": j.frictionloss,
        }
        for j in first
    }
    legs = [
        {
            "name": leg.name,
            "origin": list(leg.origin),
            "hip_to_thigh": list(leg.hip_to_thigh),
            "thigh_length": leg.thigh_length,
            "calf_length": leg.calf_length,
            "foot_radius": leg.foot_radius,
            "hip_mass": leg.hip_mass,
            "thigh_mass": leg.thigh_mass,
            "calf_mass": leg.calf_mass,
            "foot_mass": leg.foot_mass,
            "default_pose": [j.default for j in leg.joints],
            "ranges": {j.kind: [j.lower, j.upper] for j in leg.joints},
            "action_ranges": {j.kind: [j.action_lower, j.action_upper] for j in leg.joints},
        }
        for leg in desc.legs
    ]
    return {
        "name": desc.name,
        "summary": desc.summary,
        "sources": list(desc.sources),
        "joint_order": [j.kind for j in first],
        "joint_name_format": name_format(desc),
        "trunk": {
            "size": list(desc.trunk_size),
            "mass": desc.trunk_mass,
            "inertia": list(desc.trunk_inertia),
            "com": list(desc.trunk_com),
            "imu_pos": list(desc.imu_pos),
        },
        "stand": {"base_height": desc.base_height, "kp": desc.stand_kp, "kd": desc.stand_kd, "damp_kd": desc.damp_kd},
        "control": {"kp": desc.kp, "kd": desc.kd, "control_hz": desc.control_hz, "physics_hz": desc.physics_hz},
        "commands": {k: list(v) for k, v in desc.command_ranges.items()},
        "joint_types": joint_types,
        "legs": legs,
    }


def fingerprint(desc: RobotDescription) -> str:
    """A hash of everything that makes the robot (not its name, summary or sources): equal iff the same robot."""
    doc = document(desc)
    for k in ("name", "summary", "sources"):
        doc.pop(k)
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:20]


# ---- drawing one variant ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Variant:
    """One member of a family: its description, which set it belongs to, its index there, and how it was drawn."""

    desc: RobotDescription
    split: str  # "train" | "held_out"
    index: int
    factors: dict[str, float]
    tries: int  # draws it took (1: the first was valid)


def _draw(desc: RobotDescription, fc: FamilyConfig, rng: np.random.Generator) -> tuple[dict, dict[str, float]]:
    """A candidate document and the factors it was drawn with (not checked yet)."""
    f = {k: float(rng.uniform(*fc.range(k))) for k in FACTORS if k not in ("link_length", "trunk_size", "hip_position")}
    for part in ("hip_link", "thigh", "calf"):
        f[f"{part}_length"] = float(rng.uniform(*fc.range("link_length")))
    for ax in "xyz":
        f[f"trunk_{ax}"] = float(rng.uniform(*fc.range("trunk_size")))
    for ax in "xy":
        f[f"hip_{ax}"] = float(rng.uniform(*fc.range("hip_position")))
    for k in POSES:
        f[k] = float(rng.uniform(*fc.range(k)))
    s = np.array([f["trunk_x"], f["trunk_y"], f["trunk_z"]])
    doc = document(desc)
    trunk = doc["trunk"]
    size = np.asarray(desc.trunk_size)
    sq = (s * size) ** 2
    # box scaling: I_xx ~ m (Ly^2 + Lz^2); keep each axis's ratio to the box value the robot has
    box_ratio = [
        (sq[1] + sq[2]) / (size[1] ** 2 + size[2] ** 2),
        (sq[0] + sq[2]) / (size[0] ** 2 + size[2] ** 2),
        (sq[0] + sq[1]) / (size[0] ** 2 + size[1] ** 2),
    ]
    trunk["size"] = (size * s).tolist()
    trunk["mass"] = desc.trunk_mass * f["trunk_mass"]
    trunk["inertia"] = [i * f["trunk_mass"] * r for i, r in zip(desc.trunk_inertia, box_ratio, strict=True)]
    trunk["com"] = (np.asarray(desc.trunk_com) * s).tolist()
    trunk["imu_pos"] = (np.asarray(desc.imu_pos) * s).tolist()
    doc["control"]["kp"] = desc.kp * f["kp"]
    doc["control"]["kd"] = desc.kd * f["kd"]
    hip_scale = s * np.array([f["hip_x"], f["hip_y"], 1.0])
    offsets = dict(zip((j.kind for j in desc.legs[0].joints), (f[k] for k in POSES), strict=True))
    for leg, raw in zip(desc.legs, doc["legs"], strict=True):
        raw["origin"] = (np.asarray(leg.origin) * hip_scale).tolist()
        raw["hip_to_thigh"] = (np.asarray(leg.hip_to_thigh) * f["hip_link_length"]).tolist()
        raw["thigh_length"] = leg.thigh_length * f["thigh_length"]
        raw["calf_length"] = leg.calf_length * f["calf_length"]
        raw["foot_radius"] = leg.foot_radius * f["foot_radius"]
        raw["hip_mass"] = leg.hip_mass * f["leg_mass"]
        raw["thigh_mass"] = leg.thigh_mass * f["leg_mass"] * f["thigh_length"]
        raw["calf_mass"] = leg.calf_mass * f["leg_mass"] * f["calf_length"]
        raw["foot_mass"] = leg.foot_mass * f["leg_mass"]
        side = -1.0 if leg.origin[1] < 0 else 1.0  # a hip offset splays left and right legs alike
        pose = []
        for place, j in enumerate(leg.joints):
            d = offsets[j.kind] * (side if place == 0 else 1.0)
            lo, hi = (float(b) for b in target_bounds(np.array(j.lower), np.array(j.upper)))
            # the action range moves with the pose (it is chosen around the stance), cut to the runtime's margin
            raw["action_ranges"][j.kind] = [max(j.action_lower + d, lo), min(j.action_upper + d, hi)]
            pose.append(j.default + d)
        raw["default_pose"] = pose
    return doc, f


def kinematic_height(model: mujoco.MjModel, desc: RobotDescription) -> float:
    """Trunk height at which the lowest foot touches flat ground in the default pose (no load, no sag)."""
    data = mujoco.MjData(model)
    data.qpos[:] = home_qpos(desc, model, height=0.0)
    mujoco.mj_kinematics(model, data)
    feet = [model.site(leg.foot_name).id for leg in desc.legs]
    radius = np.array([leg.foot_radius for leg in desc.legs])
    return float(-(data.site_xpos[feet, 2] - radius).min())


def measured_stand(desc: RobotDescription, seconds: float) -> tuple[float, str | None]:
    """(stand height, why it is refused or None): the short stand from the kinematic height + 2 cm."""
    model = build_model(desc)
    kin = kinematic_height(model, desc)
    r = stand(model, desc, seconds=seconds, height=kin + 0.02)
    if not r.upright:
        return r.height, f"tilts {r.tilt_deg:.0f} deg standing"
    if r.height < MIN_STAND_FRAC * kin:
        return r.height, f"collapses standing ({r.height:.3f} m of {kin:.3f} m)"
    if r.highest - r.lowest > MAX_STAND_SWAY:
        return r.height, f"does not settle standing ({r.highest - r.lowest:.3f} m of sway)"
    return r.height, None


_STAND_BIAS: dict[tuple[str, float], float] = {}


def stand_bias(desc: RobotDescription, seconds: float) -> float:
    """The description's base_height minus what the short stand measures on it (m)."""
    key = (fingerprint(desc), seconds)
    if key not in _STAND_BIAS:
        _STAND_BIAS[key] = desc.base_height - measured_stand(desc, seconds)[0]
    return _STAND_BIAS[key]


def draw_variant(
    desc: RobotDescription, fc: FamilyConfig, stream: int, seed: int, index: int, exclude: frozenset[str] = frozenset()
) -> Variant:
    """Variant ``index`` of a set: the first valid draw of ``rng([stream, seed, robot, index, try])`` (reproducible
    on its own: variant i does not depend on how many others are drawn; ``robot``, a hash of the robot's name, keeps
    the families of two robots from sharing their factors)."""
    split = "train" if stream == TRAIN_STREAM else "held_out"
    why, robot = "no draw", zlib.crc32(desc.name.encode())
    for t in range(MAX_TRIES):
        rng = np.random.default_rng([stream, seed, robot, index, t])
        doc, factors = _draw(desc, fc, rng)
        doc["summary"] = f"{desc.name} family, {split} variant {index} (seed {seed}): {desc.summary}"
        try:
            v = parse_robot(doc, f"{desc.path}#{split}{index}")  # the loader's own checks
        except DescriptionError as e:
            why = str(e)
            continue
        outside = [j.name for j in v.joints if not j.action_lower <= j.default <= j.action_upper]
        if outside:
            why = f"default pose outside the action range at {outside[0]}"
            continue
        height, refused = measured_stand(v, fc.stand_seconds)
        if refused:
            why = refused
            continue
        doc["stand"]["base_height"] = round(height + stand_bias(desc, fc.stand_seconds), 6)
        v = parse_robot(doc, f"{desc.path}#{split}{index}")
        if fingerprint(v) in exclude:
            why = "equal to a held-out variant"
            continue
        return Variant(v, split, index, factors, t + 1)
    raise ValueError(
        f"family {desc.name}: {split} variant {index}: no valid draw in {MAX_TRIES} tries (last: {why}); "
        "narrow the [family] ranges"
    )


_CACHE: dict[tuple[str, str, FamilyConfig], list[Variant]] = {}  # a family is drawn once per process


def held_out_variants(desc: RobotDescription, fc: FamilyConfig) -> list[Variant]:
    """The family's fixed held-out set: never given to a training env."""
    key = ("held_out", fingerprint(desc), fc)
    if key not in _CACHE:
        _CACHE[key] = [draw_variant(desc, fc, HELD_OUT_STREAM, fc.held_out_seed, i) for i in range(fc.held_out_count)]
    return _CACHE[key]


def training_variants(desc: RobotDescription, fc: FamilyConfig) -> list[Variant]:
    """The ``count`` variants teachers train on; none equals a held-out variant (checked by fingerprint)."""
    key = ("train", fingerprint(desc), fc)
    if key not in _CACHE:
        held = frozenset(fingerprint(v.desc) for v in held_out_variants(desc, fc))
        _CACHE[key] = [draw_variant(desc, fc, TRAIN_STREAM, fc.seed, i, held) for i in range(fc.count)]
    return _CACHE[key]
