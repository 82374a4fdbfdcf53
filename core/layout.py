"""Policy layouts as data: which observation terms a policy reads, in what order and scale, and how its actions
become joint targets. One layout per framework convention ships in ``configs/layouts/*.toml``; ours is one of them.

A layout file (TOML) declares, for one policy:

* ``[[terms]]``: the observation terms, in order, each from the registry below, with ``scale`` (scalar or one value
  per element) and optional ``clip = [lo, hi]`` on the raw value *before* scaling (Isaac Lab / mjlab semantics);
  top-level ``obs_clip`` clips the scaled, assembled frame (legged_gym's ``clip_observations``, ours);
* ``[history]``: ``length`` H, ``stacking`` ``per_frame`` (whole frames one after another, ours) or ``per_term``
  (each term's H values together, Isaac Lab's ``history_length`` on a term group), ``order`` ``oldest_first`` or
  ``newest_first``; after a reset every slot holds the first frame (ours and Isaac Lab's ``CircularBuffer``);
* ``[joints]``: the policy's joint names in its order (``"robot"``: the description's order), mapped to the robot's
  joints by name, and ``default_pose`` in that order (``"robot"``: the description's);
* ``[action]``: ``mapping`` ``default_scale`` (q = default_pose + scale * a) or ``center_range``
  (q = center + range * a, center and range from the description), ``scale``, ``clip`` (|a| <= clip, omitted: none);
* ``[gains]`` ``kp`` / ``kd`` (scalar, per joint, or ``"robot"``), ``control_hz``, ``[io]`` input / output names.

``load_layout(path).resolve(desc)`` gives a ``PolicyLayout`` with every value concrete, in the policy's joint order;
that is what an exported file carries in its metadata (``unilegs.layout``) and what the runtime assembles from.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from unilegs.contract import ContractError, Stacked, projected_gravity
from unilegs.robot import RobotDescription

LAYOUTS_PACKAGE = "unilegs.configs"
LAYOUT_VERSION = 1
NATIVE = "unilegs"
"""Our own contract's layout (``configs/layouts/unilegs.toml``), used for every file without a layout entry."""


@dataclass(frozen=True)
class TermSpec:
    """One observation term of the registry: its size (None: one value per joint) and what it is."""

    size: int | None
    doc: str
    needs: str | None = None
    """A state field not every backend has (refused before the HAL opens where it is missing)."""


TERMS = {
    "base_lin_vel": TermSpec(3, "trunk linear velocity, body frame (m/s)", needs="base_lin_vel"),
    "base_ang_vel": TermSpec(3, "IMU gyro, body frame (rad/s)"),
    "projected_gravity": TermSpec(3, "R^T (0, 0, -1): (0, 0, -1) upright"),
    "command": TermSpec(3, "velocity command vx, vy (m/s), wz (rad/s)"),
    "joint_pos": TermSpec(None, "q - default_pose (rad), policy joint order"),
    "joint_vel": TermSpec(None, "dq (rad/s), policy joint order"),
    "prev_action": TermSpec(None, "the last action after the action clip, policy joint order"),
    "gait_phase": TermSpec(2, "sin, cos of 2 pi t / gait_period, t from the first WALK frame"),
}
STACKINGS = ("per_frame", "per_term")
ORDERS = ("oldest_first", "newest_first")
MAPPINGS = ("default_scale", "center_range")


def _reorder(layout: PolicyLayout) -> np.ndarray | None:
    """The robot joint of each policy joint, or None where the two orders agree (no reindexing needed)."""
    idx = layout.robot_index
    if idx is None:
        raise LayoutError("the layout is not bound to a robot yet (PolicyLayout.bind)")
    return None if np.array_equal(idx, np.arange(len(idx))) else idx


class LayoutError(ContractError):
    """A layout file is malformed or does not fit the robot or the policy file."""


# ---- the resolved layout -------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PolicyLayout(Stacked):
    """A layout made concrete for one robot; every per-joint array is in the policy's joint order."""

    name: str
    robot: str
    terms: tuple[tuple[str, int], ...]
    scales: tuple[tuple[float, ...], ...]
    clips: tuple[tuple[float, float] | None, ...]
    obs_clip: float | None
    history: int
    stacking: str
    order: str
    joint_names: tuple[str, ...]
    default_pose: np.ndarray
    mapping: str
    action_offset: np.ndarray
    action_scale: np.ndarray
    action_clip: float | None
    kp: np.ndarray
    kd: np.ndarray
    control_hz: float
    gait_period: float | None = None
    input_name: str = "obs"
    output_name: str = "actions"
    sources: tuple[str, ...] = ()
    robot_index: np.ndarray | None = field(default=None, compare=False)
    """Robot joint index of each policy joint (set by ``bind``)."""

    @property
    def needs(self) -> set[str]:
        return {need for name, _ in self.terms if (need := TERMS[name].needs)}

    def to_json(self) -> str:
        """Full precision, every field: what ``unilegs.layout`` holds in an exported file."""
        d = {
            "layout_version": LAYOUT_VERSION,
            "name": self.name,
            "robot": self.robot,
            "terms": [[n, s] for n, s in self.terms],
            "scales": [list(s) for s in self.scales],
            "clips": [None if c is None else list(c) for c in self.clips],
            "obs_clip": self.obs_clip,
            "history": self.history,
            "stacking": self.stacking,
            "order": self.order,
            "joint_names": list(self.joint_names),
            "default_pose": self.default_pose.tolist(),
            "mapping": self.mapping,
            "action_offset": self.action_offset.tolist(),
            "action_scale": self.action_scale.tolist(),
            "action_clip": self.action_clip,
            "kp": self.kp.tolist(),
            "kd": self.kd.tolist(),
            "control_hz": self.control_hz,
            "gait_period": self.gait_period,
            "input_name": self.input_name,
            "output_name": self.output_name,
            "sources": list(self.sources),
        }
        return json.dumps(d)

    @classmethod
    def from_dict(cls, d: dict) -> PolicyLayout:
        """The inverse of ``to_json`` (a file's metadata); checked like a layout file."""
        if not isinstance(d, dict):
            raise LayoutError(f"the file's unilegs.layout entry is malformed (a {type(d).__name__}, not a table)")
        try:
            if d.get("layout_version") != LAYOUT_VERSION:
                raise LayoutError(f"layout version {d.get('layout_version')!r}, runtime reads {LAYOUT_VERSION}")

            def arr(k: str) -> np.ndarray:
                return np.asarray(d[k], dtype=float)

            layout = cls(
                name=str(d["name"]),
                robot=str(d["robot"]),
                terms=tuple((str(n), int(s)) for n, s in d["terms"]),
                scales=tuple(tuple(float(v) for v in s) for s in d["scales"]),
                clips=tuple(None if c is None else (float(c[0]), float(c[1])) for c in d["clips"]),
                obs_clip=None if d["obs_clip"] is None else float(d["obs_clip"]),
                history=int(d["history"]),
                stacking=str(d["stacking"]),
                order=str(d["order"]),
                joint_names=tuple(str(j) for j in d["joint_names"]),
                default_pose=arr("default_pose"),
                mapping=str(d["mapping"]),
                action_offset=arr("action_offset"),
                action_scale=arr("action_scale"),
                action_clip=None if d["action_clip"] is None else float(d["action_clip"]),
                kp=arr("kp"),
                kd=arr("kd"),
                control_hz=float(d["control_hz"]),
                gait_period=None if d.get("gait_period") is None else float(d["gait_period"]),
                input_name=str(d.get("input_name", "obs")),
                output_name=str(d.get("output_name", "actions")),
                sources=tuple(d.get("sources", ())),
            )
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as e:
            raise LayoutError(f"the file's unilegs.layout entry is malformed ({type(e).__name__}: {e})") from e
        layout.validate()
        return layout

    def validate(self) -> None:
        """Internal consistency (sizes, names, choices); raises LayoutError naming the field."""
        n = len(self.joint_names)
        for (name, size), scale, clip in zip(self.terms, self.scales, self.clips, strict=True):
            if name not in TERMS:
                raise LayoutError(f"unknown observation term {name!r}; known: {', '.join(TERMS)}")
            want = TERMS[name].size or n
            if size != want or len(scale) != size:
                raise LayoutError(f"term {name}: size {size} / {len(scale)} scales, expected {want}")
            if clip is not None and not clip[0] < clip[1]:
                raise LayoutError(f"term {name}: clip {clip} is not [lo, hi] with lo < hi")
        if "gait_phase" in dict(self.terms) and not (self.gait_period and self.gait_period > 0):
            raise LayoutError("term gait_phase needs gait_period > 0 (s)")
        for key, choices in (("stacking", STACKINGS), ("order", ORDERS), ("mapping", MAPPINGS)):
            if getattr(self, key) not in choices:
                raise LayoutError(f"{key} {getattr(self, key)!r}: one of {', '.join(choices)}")
        if self.history < 1:
            raise LayoutError(f"history length {self.history} < 1")
        if len(set(self.joint_names)) != n:
            raise LayoutError("joint names repeat")
        for key in ("default_pose", "action_offset", "action_scale", "kp", "kd"):
            a = getattr(self, key)
            if a.shape != (n,) or not np.all(np.isfinite(a)):
                raise LayoutError(f"{key}: {n} finite values expected, got {a.tolist()}")
        if np.any(self.action_scale == 0):
            raise LayoutError("action scale 0 for some joint")
        if not self.control_hz > 0:
            raise LayoutError(f"control_hz {self.control_hz} must be > 0")

    def bind(self, desc: RobotDescription) -> PolicyLayout:
        """Map the policy's joints onto ``desc``'s by name; refuses unknown, missing or extra joints (one line)."""
        robot = list(desc.joint_names)
        unknown = [j for j in self.joint_names if j not in robot]
        if unknown:
            raise LayoutError(
                f"layout {self.name}: joint(s) {unknown} not in robot {desc.name} (its joints: {', '.join(robot)})"
            )
        missing = [j for j in robot if j not in self.joint_names]
        if missing:
            raise LayoutError(f"layout {self.name}: robot {desc.name} joint(s) {missing} are not driven by the policy")
        index = np.array([robot.index(j) for j in self.joint_names])
        object.__setattr__(self, "robot_index", index)
        return self

    def to_robot(self, per_policy_joint: np.ndarray) -> np.ndarray:
        """A per-joint array from policy order to the robot's description order."""
        out = np.empty_like(per_policy_joint)
        out[self.robot_index] = per_policy_joint
        return out


# ---- layout files --------------------------------------------------------------------------------------------------
def available_layouts() -> list[str]:
    folder = resources.files(LAYOUTS_PACKAGE).joinpath("layouts")
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def layout_path(name_or_path: str | Path) -> Path:
    path = Path(name_or_path)
    if path.suffix != ".toml":
        if str(name_or_path) not in available_layouts():
            raise LayoutError(
                f"unknown layout {name_or_path!r}; shipped: {', '.join(available_layouts())} "
                "(or pass the path of a .toml layout)"
            )
        path = Path(str(resources.files(LAYOUTS_PACKAGE).joinpath("layouts", f"{name_or_path}.toml")))
    if not path.is_file():
        raise LayoutError(f"layout file not found: {path}")
    return path


def load_layout(name_or_path: str | Path) -> LayoutFile:
    path = layout_path(name_or_path)
    try:
        raw = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise LayoutError(f"{path}: not valid TOML: {e}") from None
    except OSError as e:
        raise LayoutError(f"cannot read layout {path}: {e.strerror or e}") from None
    return LayoutFile(raw, str(path))


KEYS = {
    "name": set(),
    "summary": set(),
    "sources": set(),
    "control_hz": set(),
    "obs_clip": set(),
    "gait_period": set(),
    "history": {"length", "stacking", "order"},
    "terms": {"name", "scale", "clip"},
    "joints": {"names", "default_pose"},
    "action": {"mapping", "scale", "clip", "center", "range"},
    "gains": {"kp", "kd"},
    "io": {"input", "output"},
}
"""Every key a layout file may hold (a set: the keys of that table)."""


class LayoutFile:
    """A parsed layout file, not yet bound to a robot (``"robot"`` values are filled in by ``resolve``)."""

    def __init__(self, raw: dict, path: str = "<memory>") -> None:
        self.raw, self.path = raw, path

    def _get(self, table: dict, key: str, where: str, default=...):
        if key not in table:
            if default is ...:
                raise LayoutError(f"{self.path}: {where}{key} is missing")
            return default
        return table[key]

    def _per_joint(self, value, n: int, where: str, robot_value: np.ndarray | None) -> np.ndarray:
        if value == "robot":
            if robot_value is None:
                raise LayoutError(f'{self.path}: {where} = "robot" needs joints.names = "robot"')
            return np.array(robot_value, dtype=float)
        try:
            a = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
        except (ValueError, TypeError) as e:
            raise LayoutError(f"{self.path}: {where} must be a number or {n} numbers ({e})") from None
        return a

    def resolve(self, desc: RobotDescription) -> PolicyLayout:
        """The concrete layout for ``desc``, bound to its joints by name; every error names its field."""
        self._check_keys()
        try:
            return self._resolve(desc)
        except (TypeError, ValueError, AttributeError, IndexError) as e:  # a value of the wrong shape or type
            raise LayoutError(f"{self.path}: malformed layout ({type(e).__name__}: {e})") from None

    def _check_keys(self) -> None:
        """Unknown keys are refused, not ignored: a misspelt ``clip`` would otherwise silently not clip."""

        def check(table, allowed: set[str], where: str) -> None:
            if not isinstance(table, dict):
                raise LayoutError(f"{self.path}: {where or 'the file'} must be a table")
            extra = sorted(set(table) - allowed)
            if extra:
                raise LayoutError(
                    f"{self.path}: unknown key(s) {extra} in {where or 'the top level'}; "
                    f"known: {', '.join(sorted(allowed))}"
                )

        check(self.raw, set(KEYS), "")
        for key, allowed in KEYS.items():
            if allowed and key in self.raw:
                if key == "terms":
                    if not isinstance(self.raw[key], list):
                        raise LayoutError(f"{self.path}: terms must be an array of tables ([[terms]])")
                    for i, t in enumerate(self.raw[key]):
                        check(t, allowed, f"terms[{i}]")
                else:
                    check(self.raw[key], allowed, key)

    def _resolve(self, desc: RobotDescription) -> PolicyLayout:
        raw = self.raw
        joints = self._get(raw, "joints", "")
        names = self._get(joints, "names", "joints.")
        own = names == "robot"
        names = list(desc.joint_names) if own else names
        if not isinstance(names, list) or not all(isinstance(j, str) for j in names):
            raise LayoutError(f'{self.path}: joints.names must be "robot" or a list of joint names')
        n = len(names)
        # robot values in the policy's order only where the order is the robot's own (else they would be ambiguous)
        by_robot = (lambda a: np.asarray(a, dtype=float)) if own else (lambda a: None)
        default_pose = self._per_joint(
            self._get(joints, "default_pose", "joints."), n, "joints.default_pose", by_robot(desc.default_pose)
        )
        terms, scales, clips = [], [], []
        for i, t in enumerate(self._get(raw, "terms", "")):
            name = self._get(t, "name", f"terms[{i}].")
            if name not in TERMS:
                raise LayoutError(
                    f"{self.path}: terms[{i}].name {name!r} is not a known term; known: {', '.join(TERMS)}"
                )
            size = TERMS[name].size or n
            scale = self._per_joint(t.get("scale", 1.0), size, f"terms[{i}].scale ({name})", None)
            clip = t.get("clip")
            terms.append((name, size))
            scales.append(tuple(float(v) for v in scale))
            clips.append(None if clip is None else (float(clip[0]), float(clip[1])))
        hist = raw.get("history", {})
        action = self._get(raw, "action", "")
        mapping = self._get(action, "mapping", "action.")
        if mapping == "center_range":
            offset = self._per_joint(action.get("center", "robot"), n, "action.center", by_robot(desc.q_center))
            scale = self._per_joint(action.get("range", "robot"), n, "action.range", by_robot(desc.q_range))
        else:
            offset = default_pose.copy()
            scale = self._per_joint(self._get(action, "scale", "action."), n, "action.scale", None)
        gains = self._get(raw, "gains", "")
        kp = self._per_joint(self._get(gains, "kp", "gains."), n, "gains.kp", by_robot(np.full(n, desc.kp)))
        kd = self._per_joint(self._get(gains, "kd", "gains."), n, "gains.kd", by_robot(np.full(n, desc.kd)))
        control_hz = raw.get("control_hz", "robot")
        io = raw.get("io", {})
        try:
            layout = PolicyLayout(
                name=str(self._get(raw, "name", "")),
                robot=desc.name,
                terms=tuple(terms),
                scales=tuple(scales),
                clips=tuple(clips),
                obs_clip=None if raw.get("obs_clip") is None else float(raw["obs_clip"]),
                history=int(hist.get("length", 1)),
                stacking=str(hist.get("stacking", "per_frame")),
                order=str(hist.get("order", "oldest_first")),
                joint_names=tuple(names),
                default_pose=default_pose,
                mapping=str(mapping),
                action_offset=offset,
                action_scale=scale,
                action_clip=None if action.get("clip") is None else float(action["clip"]),
                kp=kp,
                kd=kd,
                control_hz=float(desc.control_hz if control_hz == "robot" else control_hz),
                gait_period=None if raw.get("gait_period") is None else float(raw["gait_period"]),
                input_name=str(io.get("input", "obs")),
                output_name=str(io.get("output", "actions")),
                sources=tuple(raw.get("sources", ())),
            )
        except (TypeError, ValueError) as e:
            raise LayoutError(f"{self.path}: {e}") from None
        try:
            layout.validate()
        except LayoutError as e:
            raise LayoutError(f"{self.path}: {e}") from None
        return layout.bind(desc)


def native_layout(desc: RobotDescription) -> PolicyLayout:
    """Our contract as a layout for ``desc`` (what a file written by ``unilegs-export`` without a layout means).
    Resolved each time (about a millisecond): a cache by robot name would serve a stale layout to an edited .toml."""
    return load_layout(NATIVE).resolve(desc)


def check_layout_metadata(meta: dict, desc: RobotDescription) -> PolicyLayout:
    """The layout an exported file carries, checked against the robot about to be driven (one-line errors)."""
    layout = PolicyLayout.from_dict(meta["layout"])
    if layout.robot != desc.name:
        raise LayoutError(f"the policy was wrapped for robot {layout.robot!r}, not {desc.name!r}")
    if int(meta.get("obs_size", -1)) != layout.size:
        raise LayoutError(f"obs_size {meta.get('obs_size')} does not match the layout's {layout.size}")
    return layout.bind(desc)


# ---- assembly ------------------------------------------------------------------------------------------------------
class LayoutObservation:
    """Assembles a layout's observation from HAL states and keeps its history (one environment).

    The frame is built term by term (raw value -> per-term clip -> concatenation -> scale -> ``obs_clip``); history
    is kept frame-major, oldest first, as float32 (H, F), and reordered by one precomputed index for per-term or
    newest-first stacking, so ``flat()`` stays a view for our own layout. The API mirrors
    ``contract.ObservationHistory`` (``reset`` / ``push`` / ``flat``) so the loop uses either alike.
    """

    def __init__(self, layout: PolicyLayout) -> None:
        self.layout = layout
        self.index = _reorder(layout)
        self.default_pose = layout.default_pose
        self.scale = np.concatenate([np.asarray(s, dtype=np.float64) for s in layout.scales])
        slices, start = [], 0
        for _, size in layout.terms:
            slices.append(slice(start, start + size))
            start += size
        self.clips = [(i, c) for i, c in enumerate(layout.clips) if c is not None]
        self.names = [name for name, _ in layout.terms]
        self.obs_clip = layout.obs_clip
        self.dt = 1.0 / layout.control_hz
        self.buffer = np.zeros((1, layout.history, layout.frame_size), dtype=np.float32)
        self.perm = self._permutation(slices)
        self.steps = 0
        self._lin_vel: np.ndarray | None = None

    def _permutation(self, slices: list[slice]) -> np.ndarray | None:
        """Index of each output element in the (H, F) frame-major oldest-first buffer; None when it is the identity."""
        h, f = self.layout.history, self.layout.frame_size
        frames = list(range(h)) if self.layout.order == "oldest_first" else list(range(h - 1, -1, -1))
        if self.layout.stacking == "per_frame" or h == 1:
            perm = [k * f + j for k in frames for j in range(f)]
        else:
            perm = [k * f + j for s in slices for k in frames for j in range(s.start, s.stop)]
        order = np.array(perm)
        return None if np.array_equal(order, np.arange(h * f)) else order

    def _raw(self, name: str, state, command: np.ndarray, prev_action: np.ndarray) -> np.ndarray:
        idx = self.index
        if name == "base_ang_vel":
            return state.gyro
        if name == "projected_gravity":
            return projected_gravity(state.quat)
        if name == "command":
            return command
        if name == "joint_pos":
            return (state.q if idx is None else state.q[idx]) - self.default_pose
        if name == "joint_vel":
            return state.dq if idx is None else state.dq[idx]
        if name == "prev_action":
            return prev_action
        if name == "base_lin_vel":
            v = self._lin_vel if self._lin_vel is not None else getattr(state, "base_lin_vel", None)
            if v is None:
                raise LayoutError(
                    "the policy reads base_lin_vel: the backend's state has none and no fresh value came from a source"
                )
            return v
        period = self.layout.gait_period
        if period is None:  # refused at load for a layout with gait_phase; here for the type checker
            raise LayoutError("gait_phase needs the layout's gait_period")
        phase = 2.0 * math.pi * ((self.steps * self.dt / period) % 1.0)  # gait_phase
        return np.array([math.sin(phase), math.cos(phase)])

    def frame(
        self, state, command: np.ndarray, prev_action: np.ndarray, base_lin_vel: np.ndarray | None = None
    ) -> np.ndarray:
        """The newest frame (F,), float64, from a state with ``gyro``, ``quat``, ``q``, ``dq`` (robot order) and,
        where the layout reads it, ``base_lin_vel`` (the argument, from an external source, else the state's);
        ``prev_action`` is in the policy's joint order."""
        self._lin_vel = base_lin_vel
        parts = [self._raw(name, state, command, prev_action) for name in self.names]
        for i, (lo, hi) in self.clips:
            parts[i] = np.clip(parts[i], lo, hi)
        frame = np.concatenate(parts) * self.scale
        return frame if self.obs_clip is None else np.clip(frame, -self.obs_clip, self.obs_clip)

    def restart(self) -> None:
        """The next frame is the first of a new WALK (t = 0 for gait_phase)."""
        self.steps = 0

    def reset(self, frame: np.ndarray) -> None:
        """Fill every slot with ``frame`` (1, F), the first frame of a WALK; the next one is one period later."""
        self.buffer[:] = np.asarray(frame, dtype=np.float32)[:, None, :]
        self.steps = 1

    def push(self, frame: np.ndarray) -> None:
        """Append the newest frame (1, F), drop the oldest."""
        self.buffer[:, :-1] = self.buffer[:, 1:]
        self.buffer[:, -1] = frame
        self.steps += 1

    def flat(self) -> np.ndarray:
        """(1, size) in the layout's stacking and order."""
        flat = self.buffer.reshape(1, -1)
        return flat if self.perm is None else flat[:, self.perm]


class LayoutActionMapping:
    """Policy actions (policy joint order) <-> joint targets (robot order); the API of ``contract.ActionMapping``."""

    def __init__(self, layout: PolicyLayout) -> None:
        self.layout = layout
        self.index = _reorder(layout)
        self.offset, self.scale, self.limit = layout.action_offset, layout.action_scale, layout.action_clip

    def clip(self, action: np.ndarray) -> np.ndarray:
        return action if self.limit is None else np.clip(action, -self.limit, self.limit)

    def to_targets(self, action: np.ndarray) -> np.ndarray:
        target = self.offset + self.clip(action) * self.scale
        if self.index is None:
            return target
        out = np.empty_like(target)
        out[self.index] = target
        return out

    def to_action(self, q_target: np.ndarray) -> np.ndarray:
        """The action that asks for ``q_target`` (robot order): the loop's 'previous action' when WALK starts."""
        q = q_target if self.index is None else q_target[self.index]
        return self.clip((q - self.offset) / self.scale)
