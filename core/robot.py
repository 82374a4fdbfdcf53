"""Robot descriptions: joints by name, limits, default pose, PD gains, geometry and masses.

A description is a TOML file in ``configs/robots/`` (see ``configs/robots/README.md`` for every field). Every leg is a
3-joint chain: an abduction joint at the leg's origin on the trunk, a thigh joint after a short offset, a knee joint
after the thigh, and a spherical foot after the calf. The joint order of the robot is: legs in file order, and in each
leg the joints in ``joint_order``; joint names are ``joint_name_format`` filled with the leg and joint names.

The loader validates everything it reads and names the bad field (``legs[2].default_pose``) in its error, so a wrong
file fails at load time, never half-way through a run.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from string import Formatter
from typing import Any

import numpy as np

from unilegs.checks import unknown_keys

ROBOTS_PACKAGE = "unilegs.configs"
# Sanity bounds for a description's numbers: far beyond any legged robot, near enough to refuse a typo (1e6 m) that
# would hang the simulator or a real controller. Lengths in m, masses in kg, angles in rad.
MAX_LENGTH, MAX_MASS, MAX_ANGLE, MAX_FILE_BYTES = 5.0, 1000.0, 4 * math.pi, 1 << 20
JOINT_MARGIN = 0.05
"""rad the runtime keeps joint targets clear of each mechanical limit (``unilegs.contract.TargetLimits``)."""


COMMAND_AXES = ("vx", "vy", "wz")  # the command term of the observation, in this order


def target_bounds(lower: np.ndarray, upper: np.ndarray, margin: float = JOINT_MARGIN) -> tuple[np.ndarray, np.ndarray]:
    """The joint range minus the margin, never squeezing a short range by more than a quarter of its half-width."""
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    m = np.minimum(margin, 0.25 * 0.5 * (upper - lower))
    return lower + m, upper - m


class DescriptionError(ValueError):
    """A robot description is missing, malformed or inconsistent; the message names the field."""


@dataclass(frozen=True)
class JointSpec:
    """One actuated joint."""

    name: str
    leg: str
    kind: str
    axis: tuple[float, float, float]
    lower: float
    upper: float
    torque_limit: float
    velocity_limit: float
    default: float
    action_lower: float
    action_upper: float
    armature: float
    damping: float
    frictionloss: float


@dataclass(frozen=True)
class LegSpec:
    """One leg: where it attaches to the trunk and the geometry and masses of its links."""

    name: str
    origin: tuple[float, float, float]
    hip_to_thigh: tuple[float, float, float]
    thigh_length: float
    calf_length: float
    foot_radius: float
    hip_mass: float
    thigh_mass: float
    calf_mass: float
    foot_mass: float
    joints: tuple[JointSpec, ...]

    @property
    def foot_name(self) -> str:
        return f"{self.name}_foot"


@dataclass(frozen=True)
class RobotDescription:
    """A validated robot description. Arrays are in the robot's joint order."""

    name: str
    summary: str
    sources: tuple[str, ...]
    trunk_size: tuple[float, float, float]
    trunk_mass: float
    trunk_inertia: tuple[float, float, float]
    trunk_com: tuple[float, float, float]
    imu_pos: tuple[float, float, float]
    base_height: float
    kp: float
    kd: float
    stand_kp: float
    stand_kd: float
    damp_kd: float
    control_hz: float
    physics_hz: float
    command_ranges: dict[str, tuple[float, float]]
    legs: tuple[LegSpec, ...]
    menagerie: dict[str, str] | None
    path: str

    # ---- joint-order views -------------------------------------------------------------------------------------
    @property
    def joints(self) -> tuple[JointSpec, ...]:
        return tuple(j for leg in self.legs for j in leg.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def foot_names(self) -> tuple[str, ...]:
        return tuple(leg.foot_name for leg in self.legs)

    @property
    def num_joints(self) -> int:
        return len(self.joints)

    @property
    def num_legs(self) -> int:
        return len(self.legs)

    def _arr(self, attr: str) -> np.ndarray:
        return np.array([getattr(j, attr) for j in self.joints], dtype=np.float64)

    @property
    def default_pose(self) -> np.ndarray:
        return self._arr("default")

    @property
    def joint_lower(self) -> np.ndarray:
        return self._arr("lower")

    @property
    def joint_upper(self) -> np.ndarray:
        return self._arr("upper")

    @property
    def torque_limit(self) -> np.ndarray:
        return self._arr("torque_limit")

    @property
    def velocity_limit(self) -> np.ndarray:
        return self._arr("velocity_limit")

    @property
    def q_center(self) -> np.ndarray:
        """Centre of each joint's action range (the paper's q_center)."""
        return 0.5 * (self._arr("action_lower") + self._arr("action_upper"))

    @property
    def q_range(self) -> np.ndarray:
        """Half-width of each joint's action range (the paper's q_range): a = ±1 reaches its ends."""
        return 0.5 * (self._arr("action_upper") - self._arr("action_lower"))

    @property
    def command_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) of the (vx, vy, wz) command, the order of the observation's command term."""
        lo, hi = zip(*(self.command_ranges[k] for k in COMMAND_AXES), strict=True)
        return np.array(lo, dtype=np.float64), np.array(hi, dtype=np.float64)

    @property
    def leg_length(self) -> float:
        """Thigh plus calf length of the first leg, the unit of the terrain step heights."""
        return self.legs[0].thigh_length + self.legs[0].calf_length

    @property
    def total_mass(self) -> float:
        legs = sum(lg.hip_mass + lg.thigh_mass + lg.calf_mass + lg.foot_mass for lg in self.legs)
        return self.trunk_mass + legs

    @property
    def control_decimation(self) -> int:
        return int(round(self.physics_hz / self.control_hz))


# ---- loading -------------------------------------------------------------------------------------------------------
def available_robots() -> list[str]:
    """Names of the descriptions shipped in ``configs/robots``."""
    folder = resources.files(ROBOTS_PACKAGE).joinpath("robots")
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_robot(name_or_path: str | Path) -> RobotDescription:
    """Load and validate a description by shipped name (``go2``) or by path to a TOML file."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        if str(name_or_path) not in available_robots():
            raise DescriptionError(
                f"unknown robot {name_or_path!r}; shipped robots: {', '.join(available_robots())} "
                "(or pass the path of a .toml description)"
            )
        path = Path(str(resources.files(ROBOTS_PACKAGE).joinpath("robots", f"{name_or_path}.toml")))
    if not path.is_file():
        raise DescriptionError(f"robot description file not found: {path}")
    try:
        data = path.read_bytes()
    except OSError as e:
        raise DescriptionError(f"cannot read robot description {path}: {e.strerror or e}") from e
    if len(data) > MAX_FILE_BYTES:
        raise DescriptionError(f"{path}: {len(data)} bytes is not a robot description (limit {MAX_FILE_BYTES})")
    try:
        raw = tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError as e:
        raise DescriptionError(f"{path}: not UTF-8 text (byte 0x{data[e.start]:02x} at offset {e.start})") from None
    except tomllib.TOMLDecodeError as e:
        raise DescriptionError(f"{path}: not valid TOML: {e}") from e
    try:
        return parse_robot(raw, str(path))
    except DescriptionError as e:
        raise DescriptionError(f"{path}: {e}") from None


class _Fields:
    """Typed access to a TOML table that names the offending field on error.

    Every key the loader asks for (present or not) is remembered, and every table opened is listed in ``registry``;
    ``refuse_unknown`` then refuses any key nobody asked for, so a typo (``dampkd``) is an error with a did-you-mean
    instead of a silently used default."""

    def __init__(self, table: Any, where: str, registry: list[_Fields] | None = None) -> None:
        if not isinstance(table, dict):
            raise DescriptionError(f"{where or 'top level'} must be a table")
        self.t, self.where = table, where
        self.asked: set[str] = set()
        self.registry = [] if registry is None else registry
        self.registry.append(self)

    def _key(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else key

    def declare(self, *keys: str) -> None:
        """Keys that are valid here even when this file never needs them (a shared default every leg overrides)."""
        self.asked.update(keys)

    def refuse_unknown(self) -> None:
        for f in self.registry:
            msg = unknown_keys(f.where, list(f.t), f.asked)
            if msg:
                raise DescriptionError(msg)

    def has(self, key: str) -> bool:
        self.asked.add(key)
        return key in self.t

    def get(self, key: str, default: Any = ...) -> Any:
        self.asked.add(key)
        if key not in self.t:
            if default is ...:
                raise DescriptionError(f"missing field {self._key(key)}")
            return default
        return self.t[key]

    def string(self, key: str, default: Any = ...) -> str:
        v = self.get(key, default)
        if not isinstance(v, str) or not v:
            raise DescriptionError(f"{self._key(key)} must be a non-empty string, got {v!r}")
        return v

    def number(
        self, key: str, default: Any = ..., *, positive: bool = False, nonneg: bool = False, hi: float | None = None
    ) -> float:
        v = self.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise DescriptionError(f"{self._key(key)} must be a finite number, got {v!r}")
        if positive and v <= 0:
            raise DescriptionError(f"{self._key(key)} must be > 0, got {v!r}")
        if nonneg and v < 0:
            raise DescriptionError(f"{self._key(key)} must be >= 0, got {v!r}")
        if hi is not None and v > hi:  # a 1e6 m thigh once hung the simulator instead of failing here
            raise DescriptionError(f"{self._key(key)} = {v!r} is beyond any legged robot (at most {hi:g})")
        return float(v)

    def vector3(
        self, key: str, default: Any = ..., *, positive: bool = False, bound: float | None = None
    ) -> tuple[float, float, float]:
        x, y, z = self.vector(key, 3, default, positive=positive, bound=bound)
        return x, y, z

    def vector(
        self, key: str, n: int, default: Any = ..., *, positive: bool = False, bound: float | None = None
    ) -> tuple[float, ...]:
        v = self.get(key, default)
        ok = isinstance(v, list | tuple) and len(v) == n
        ok = ok and all(not isinstance(x, bool) and isinstance(x, int | float) and math.isfinite(x) for x in v)
        if not ok:
            raise DescriptionError(f"{self._key(key)} must be a list of {n} finite numbers, got {v!r}")
        if positive and any(x <= 0 for x in v):
            raise DescriptionError(f"{self._key(key)} must be all > 0, got {v!r}")
        if bound is not None and any(abs(x) > bound for x in v):
            raise DescriptionError(
                f"{self._key(key)} = {v!r} is beyond any legged robot (each at most {bound:g} in magnitude)"
            )
        return tuple(float(x) for x in v)

    def table(self, key: str, default: Any = ...) -> _Fields:
        return _Fields(self.get(key, default), self._key(key), self.registry)


def _interval(f: _Fields, key: str, default: Any = ..., bound: float = MAX_ANGLE) -> tuple[float, float]:
    lo, hi = f.vector(key, 2, default, bound=bound)
    if not lo < hi:
        raise DescriptionError(f"{f._key(key)} must be [lower, upper] with lower < upper, got {[lo, hi]}")
    return lo, hi


def parse_robot(raw: dict, path: str = "<memory>") -> RobotDescription:
    """Validate a parsed TOML document into a ``RobotDescription``."""
    top = _Fields(raw, "")
    name = top.string("name")
    trunk = top.table("trunk")
    stand = top.table("stand")
    control = top.table("control")
    leg_defaults = top.table("leg", {})
    joint_types = top.table("joint_types")
    joint_order = top.get("joint_order")
    if not (isinstance(joint_order, list) and len(joint_order) == 3 and all(isinstance(k, str) for k in joint_order)):
        raise DescriptionError(f"joint_order must list the 3 joint kinds of a leg, got {joint_order!r}")
    name_format = _name_format(top.string("joint_name_format", "{leg}_{joint}_joint"))
    kinds = {k: joint_types.table(k) for k in joint_order}

    raw_legs = top.get("legs")
    if not isinstance(raw_legs, list) or len(raw_legs) < 2:
        raise DescriptionError("legs must be an array of at least 2 [[legs]] tables")
    legs = []
    for i, raw_leg in enumerate(raw_legs):
        legs.append(
            _parse_leg(_Fields(raw_leg, f"legs[{i}]", top.registry), leg_defaults, kinds, joint_order, name_format)
        )
    names = [j.name for leg in legs for j in leg.joints]
    if len(set(names)) != len(names):
        raise DescriptionError("joint names are not unique (check legs[].name and joint_name_format)")

    commands = top.table("commands", {})
    command_ranges = {
        k: _interval(commands, k, d, bound=10.0)
        for k, d in (("vx", [-1.0, 1.0]), ("vy", [-0.5, 0.5]), ("wz", [-1.0, 1.0]))
    }
    menagerie = top.get("menagerie", None)
    if menagerie is not None:
        m = _Fields(menagerie, "menagerie")
        menagerie = {
            "robot": m.string("robot"),
            "entry": m.string("entry"),
            "base_body": m.string("base_body"),
            "imu_site": m.string("imu_site", "imu"),
            "joint_format": m.string("joint_format", name_format),
        }

    physics_hz = control.number("physics_hz", 200.0, positive=True, hi=10_000.0)
    control_hz = control.number("control_hz", 50.0, positive=True, hi=1000.0)
    if abs(physics_hz / control_hz - round(physics_hz / control_hz)) > 1e-9:
        raise DescriptionError("control.physics_hz must be a whole multiple of control.control_hz")
    sources = top.get("sources", [])
    if not isinstance(sources, list) or not all(isinstance(s, str) for s in sources):
        raise DescriptionError("sources must be a list of strings")
    leg_defaults.declare("hip_to_thigh", *_GEOMETRY)  # shared values that every leg may override
    for jt in kinds.values():
        jt.declare("range", "action_range")
    desc = RobotDescription(
        name=name,
        summary=top.string("summary", name),
        sources=tuple(sources),
        trunk_size=trunk.vector3("size", positive=True, bound=MAX_LENGTH),
        trunk_mass=trunk.number("mass", positive=True, hi=MAX_MASS),
        trunk_inertia=trunk.vector3("inertia", positive=True, bound=MAX_MASS),
        trunk_com=trunk.vector3("com", [0.0, 0.0, 0.0], bound=MAX_LENGTH),
        imu_pos=trunk.vector3("imu_pos", [0.0, 0.0, 0.0], bound=MAX_LENGTH),
        base_height=stand.number("base_height", positive=True, hi=MAX_LENGTH),
        stand_kp=stand.number("kp", positive=True, hi=10_000.0),
        stand_kd=stand.number("kd", nonneg=True, hi=1000.0),
        damp_kd=stand.number("damp_kd", 1.0, positive=True, hi=1000.0),
        kp=control.number("kp", 20.0, positive=True, hi=10_000.0),
        kd=control.number("kd", 0.5, nonneg=True, hi=1000.0),
        control_hz=control_hz,
        physics_hz=physics_hz,
        command_ranges=command_ranges,
        legs=tuple(legs),
        menagerie=menagerie,
        path=path,
    )
    top.refuse_unknown()
    return desc


_GEOMETRY = ("thigh_length", "calf_length", "foot_radius", "hip_mass", "thigh_mass", "calf_mass", "foot_mass")


def _name_format(fmt: str) -> str:
    """``joint_name_format`` must use exactly the fields {leg} and {joint} (each once at most), nothing else."""
    try:
        fields = [f for _, f, _, _ in Formatter().parse(fmt) if f is not None]
    except ValueError as e:
        raise DescriptionError(
            f"joint_name_format {fmt!r} is not a valid format string ({e}); write it like '{{leg}}_{{joint}}_joint'"
        ) from None
    if sorted(fields) != ["joint", "leg"]:
        raise DescriptionError(
            f"joint_name_format {fmt!r} must contain {{leg}} and {{joint}} once each and no other "
            f"field (found {fields}); write it like '{{leg}}_{{joint}}_joint'"
        )
    try:
        fmt.format(leg="FR", joint="hip")
    except (ValueError, KeyError, IndexError, AttributeError) as e:  # a format spec such as {leg:d}
        raise DescriptionError(f"joint_name_format {fmt!r} cannot be filled with names ({e})") from None
    return fmt


def _parse_leg(
    f: _Fields, defaults: _Fields, kinds: dict[str, _Fields], joint_order: list[str], name_format: str
) -> LegSpec:
    """One [[legs]] entry; geometry falls back to the shared [leg] table, mirrored in y for right-side legs."""
    name = f.string("name")
    origin = f.vector3("origin", bound=MAX_LENGTH)

    def geom(key: str, **kw: Any) -> float:
        src = f if f.has(key) else defaults
        return src.number(key, **kw)

    if f.has("hip_to_thigh"):
        hip_to_thigh = f.vector3("hip_to_thigh", bound=MAX_LENGTH)
    else:  # shared offset is written for a left leg (+y); mirror it for legs on the right (origin y < 0)
        x, y, z = defaults.vector3("hip_to_thigh", bound=MAX_LENGTH)
        hip_to_thigh = (x, -y if origin[1] < 0 else y, z)
    default_pose = f.vector("default_pose", 3)
    ranges = f.table("ranges", {})
    action_ranges = f.table("action_ranges", {})
    joints = []
    for k, (kind, default) in enumerate(zip(joint_order, default_pose, strict=True)):
        jt = kinds[kind]
        lower, upper = _interval(ranges, kind) if ranges.has(kind) else _interval(jt, "range")
        if action_ranges.has(kind):
            a_lo, a_hi = _interval(action_ranges, kind)
            a_field = action_ranges._key(kind)
        elif jt.has("action_range"):
            a_lo, a_hi = _interval(jt, "action_range")
            a_field = f"{jt._key('action_range')} (for {f.where})"
        else:
            a_lo, a_hi = lower, upper
            a_field = f"{f.where} {kind} action range"
        if not (lower <= a_lo < a_hi <= upper):
            raise DescriptionError(f"{a_field} = {[a_lo, a_hi]} is not inside the {kind} joint range {[lower, upper]}")
        t_lo, t_hi = (float(b) for b in target_bounds(np.array(lower), np.array(upper)))
        if a_lo < t_lo - 1e-9 or a_hi > t_hi + 1e-9:  # the runtime would clamp the ends of the policy's range
            raise DescriptionError(
                f"{a_field} = {[a_lo, a_hi]} reaches into the runtime's {JOINT_MARGIN} rad joint "
                f"margin: keep it inside [{t_lo:.4f}, {t_hi:.4f}] for the {kind} range "
                f"{[lower, upper]}"
            )
        if not lower <= default <= upper:
            raise DescriptionError(
                f"{f.where}.default_pose[{k}] = {default} is outside the {kind} joint range {[lower, upper]}"
            )
        axis = jt.vector3("axis")
        if abs(np.linalg.norm(axis) - 1.0) > 1e-6:
            raise DescriptionError(f"joint_types.{kind}.axis must be a unit vector, got {list(axis)}")
        joints.append(
            JointSpec(
                name=name_format.format(leg=name, joint=kind),
                leg=name,
                kind=kind,
                axis=axis,
                lower=lower,
                upper=upper,
                torque_limit=jt.number("torque_limit", positive=True, hi=10_000.0),
                velocity_limit=jt.number("velocity_limit", positive=True, hi=1000.0),
                default=default,
                action_lower=a_lo,
                action_upper=a_hi,
                armature=jt.number("armature", 0.01, nonneg=True, hi=100.0),
                damping=jt.number("damping", 0.0, nonneg=True, hi=1000.0),
                frictionloss=jt.number("frictionloss", 0.0, nonneg=True, hi=1000.0),
            )
        )
    return LegSpec(
        name=name,
        origin=origin,
        hip_to_thigh=hip_to_thigh,
        thigh_length=geom("thigh_length", positive=True, hi=MAX_LENGTH),
        calf_length=geom("calf_length", positive=True, hi=MAX_LENGTH),
        foot_radius=geom("foot_radius", positive=True, hi=1.0),
        hip_mass=geom("hip_mass", positive=True, hi=MAX_MASS),
        thigh_mass=geom("thigh_mass", positive=True, hi=MAX_MASS),
        calf_mass=geom("calf_mass", positive=True, hi=MAX_MASS),
        foot_mass=geom("foot_mass", positive=True, hi=MAX_MASS),
        joints=tuple(joints),
    )
