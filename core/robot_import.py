"""``unilegs.robot_import``: a robot description derived from an MJCF or URDF model (``unilegs-robot import``).

Read from the model, in the trunk frame with every joint at 0:

* legs: each subtree of the trunk that holds hinge joints is a leg and must be a chain of exactly 3 (abduction,
  thigh, knee, proximal to distal); legs in the model's order. Joint names must read ``<leg>_<kind>_...`` in one
  pattern (split at ``_``: the parts that change with the leg, those that change with the kind), which becomes
  ``joint_name_format``, so the description's names are the model's and the runtime maps them by name;
* joints: axes (one per kind, the same on every leg: the description format has no per-leg axis), ranges (per leg
  where they differ), armature / damping / friction loss (the first leg's; a note where legs differ), torque limits
  from the actuators' force range (or a motor's control range x gear, or the joint's actuator force range);
* geometry: leg origin = abduction axis anchor; ``hip_to_thigh`` = thigh anchor - abduction anchor, plus any offset
  along the thigh / knee axis (it commutes with those joints); thigh = thigh anchor -> knee anchor; calf = knee
  anchor -> centre of the farthest colliding sphere below the knee (the foot; its radius is the foot radius). The
  builtin model hangs both links straight down at 0: a link that the file bends is noted with its angle;
* masses: each segment's bodies (trunk: everything not in a leg); the trunk inertia is the combined tensor at the
  combined COM, rotated into trunk axes (its diagonal is written; the largest off-diagonal term is noted);
* trunk size: the trunk body's largest colliding box, else the bounding box of the trunk's colliding geoms;
* default pose: ``--pose`` (3 numbers: every leg, the abduction sign flipped on right legs; or 3 per leg), else the
  keyframe ``home`` (or the first keyframe);
* action ranges: around the default pose, the spans of the training quadrupeds' (abduction +-0.5 beyond the legs'
  defaults, thigh +-0.8, knee 0.9 flexing / 0.6 extending), ``CLEAR`` inside the runtime's joint margin;
* base height: measured, 5 s of PD with the stand gains on the file's own model (``unilegs.stand``).

Not in an MJCF, so given by flags with stated defaults: velocity limit, policy and stand gains.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Sequence
from pathlib import Path

import mujoco
import numpy as np

from unilegs.mjcf import compile_spec, fit_spec, read_spec
from unilegs.robot import DescriptionError, RobotDescription, parse_robot, target_bounds
from unilegs.stand import stand

HINGE, FREE = mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_FREE
NOMINAL_MASS = 1e-3
"""kg given to a link the model has no separate body for (the description needs every mass > 0); a foot inside the
calf body takes it from the calf's mass."""
ACTION_SPAN = ((0.5, 0.5), (0.8, 0.8), (0.9, 0.6))
"""(beyond the lowest default, beyond the highest) per joint position; the knee's pair is (flexing, extending)."""
CLEAR = 0.005
"""rad an action range keeps clear of the runtime's target bounds: an end exactly on a bound is clamped (and counted
as a joint_range limit) by float rounding at every tick it is reached (the shipped A1 keeps 0.004)."""
BENT_NOTE_RAD = math.radians(2.0)


def import_robot(
    path: str | Path,
    pose: Sequence[float] | None = None,
    name: str | None = None,
    torque_limit: float | None = None,
    velocity_limit: float = 30.0,
    kp: float = 20.0,
    kd: float = 0.5,
    stand_kp: float = 60.0,
    stand_kd: float = 3.0,
    note: Callable[[str], None] = print,
) -> tuple[dict, RobotDescription, list[str]]:
    """Derive a description from ``path``; returns (the TOML document, the parsed description, notes)."""
    path = Path(path)
    notes: list[str] = []

    def add(text: str) -> None:
        notes.append(text)
        note(text)

    spec = read_spec(path, add)
    if not any(j.type == FREE for j in spec.joints) and path.suffix.lower() == ".urdf" and spec.worldbody.first_body():
        spec.worldbody.first_body().add_freejoint()  # a URDF has no floating base: its root link is the trunk
        add(f"{path}: a URDF has no floating base; a free joint was added to its root link")
    model = compile_spec(spec, str(path))
    r = _Reader(model, str(path), add)
    raw = r.document(pose, name or _name(spec, path), torque_limit, velocity_limit, kp, kd, stand_kp, stand_kd)
    raw["sources"] = [
        f"{path.name} (sha256 {hashlib.sha256(path.read_bytes()).hexdigest()[:16]}): derived by "
        "unilegs-robot import (unilegs.robot_import); base height measured by a 5 s stand on it"
    ]
    desc = parse_robot(raw, str(path))
    fitted, joints = fit_spec(spec, desc, str(path))
    result = stand(compile_spec(fitted, str(path)), desc, joints)
    if not result.upright or result.height < 0.5 * desc.base_height:
        add(
            f"{path}: the stand in the default pose did not hold (trunk {result.height:.3f} m, tilt "
            f"{result.tilt_deg:.0f} deg): check the pose (--pose) and the stand gains"
        )
    raw["stand"]["base_height"] = round(result.height, 4)
    return raw, parse_robot(raw, str(path)), notes


def _name(spec: mujoco.MjSpec, path: Path) -> str:
    text = spec.modelname or path.stem
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in text) or "robot"


class _Reader:
    """The compiled model at its zero pose (trunk at the origin), read into description fields."""

    def __init__(self, model: mujoco.MjModel, where: str, note: Callable[[str], None]) -> None:
        self.m, self.where, self.note = model, where, note
        self.d = mujoco.MjData(model)
        self.d.qpos[:] = model.qpos0
        self.d.qpos[:7] = [0, 0, 0, 1, 0, 0, 0]
        mujoco.mj_forward(model, self.d)
        self.trunk = int(model.jnt_bodyid[0])
        odd = [model.joint(j).name or f"#{j}" for j in range(1, model.njnt) if model.jnt_type[j] != HINGE]
        if odd:
            raise DescriptionError(f"{where}: joints {odd} are not hinges; a leg is 3 hinge joints")

    # ---- frames and trees ---------------------------------------------------------------------------------------
    def local(self, x: np.ndarray) -> np.ndarray:
        return self.d.xmat[self.trunk].reshape(3, 3).T @ (np.asarray(x) - self.d.xpos[self.trunk])

    def subtree(self, body: int) -> set[int]:
        out, parent = {body}, self.m.body_parentid
        for b in range(body + 1, self.m.nbody):  # MuJoCo numbers bodies depth-first: a subtree follows its root
            if parent[b] in out:
                out.add(b)
        return out

    def legs(self) -> list[list[int]]:
        """Per leg, its 3 hinge joints proximal to distal, legs in the model's order."""
        m = self.m
        groups: dict[int, list[int]] = {}
        for j in range(1, m.njnt):
            b = int(m.jnt_bodyid[j])
            while m.body_parentid[b] != self.trunk:
                if b == 0:
                    raise DescriptionError(f"{self.where}: joint {m.joint(j).name} is not on the trunk's subtree")
                b = int(m.body_parentid[b])
            groups.setdefault(b, []).append(j)
        legs = []
        for root, js in groups.items():
            names = [m.joint(j).name for j in js]
            chain = all(
                int(m.jnt_bodyid[b]) in self.subtree(int(m.jnt_bodyid[a])) for a, b in zip(js, js[1:], strict=False)
            )
            if len(js) != 3 or not chain:
                raise DescriptionError(
                    f"{self.where}: the limb at body {m.body(root).name!r} has joints {names}; "
                    "each leg must be a chain of exactly 3 hinge joints (abduction, thigh, knee)"
                )
            legs.append(js)
        if len(legs) < 2:
            raise DescriptionError(f"{self.where}: {len(legs)} leg(s) found below the trunk; a legged robot has >= 2")
        return legs

    # ---- the document -------------------------------------------------------------------------------------------
    def document(self, pose, name, torque_limit, velocity_limit, kp, kd, stand_kp, stand_kd) -> dict:
        legs = self.legs()
        fmt, leg_names, kinds = name_pattern([[self.m.joint(j).name for j in js] for js in legs], self.where)
        geo = [self.leg_geometry(js) for js in legs]
        defaults = self.default_pose(legs, pose, [g["origin"][1] < 0 for g in geo])
        types = {k: self.joint_type([js[i] for js in legs], torque_limit, velocity_limit) for i, k in enumerate(kinds)}
        out_legs = []
        for n, js, g, q in zip(leg_names, legs, geo, defaults, strict=True):
            entry = {"name": n, **g, "default_pose": [round(float(v), 6) for v in q]}
            ranges = {k: self.range(j) for k, j in zip(kinds, js, strict=True)}
            differ = {k: v for k, v in ranges.items() if v != types[k]["range"]}
            if differ:
                entry["ranges"] = differ
            entry["action_ranges"] = self.action_ranges(kinds, ranges, q, defaults)
            out_legs.append(entry)
        return {
            "name": name,
            "summary": f"{name}, imported from {Path(self.where).name} by unilegs-robot import",
            "joint_order": kinds,
            "joint_name_format": fmt,
            "trunk": self.trunk_fields(set().union(*(self.subtree(int(self.m.jnt_bodyid[js[0]])) for js in legs))),
            "stand": {
                "base_height": round(self.stand_height(legs, defaults, geo), 4),
                "kp": stand_kp,
                "kd": stand_kd,
                "damp_kd": stand_kd,
            },
            "control": {"kp": kp, "kd": kd, "control_hz": 50.0, "physics_hz": 200.0},
            "joint_types": types,
            "legs": out_legs,
        }

    def leg_geometry(self, js: list[int]) -> dict:
        m, d = self.m, self.d
        a = [self.local(d.xanchor[j]) for j in js]
        u = [self.local(d.xaxis[j] + d.xpos[self.trunk]) for j in js]
        foot_geom = self.foot(js[2])
        f = self.local(d.geom_xpos[foot_geom])
        offset = a[1] - a[0]
        links = []
        for start, end, axis in ((a[1], a[2], u[1]), (a[2], f, u[2])):
            v = end - start
            along = float(v @ axis) * axis  # commutes with the joint: folded into hip_to_thigh
            offset, link = offset + along, v - along
            links.append(link)
        if abs(float(u[1] @ u[2])) < 0.999:
            raise DescriptionError(
                f"{self.where}: joints {m.joint(js[1]).name} and {m.joint(js[2]).name} are not "
                "parallel; the description's leg has parallel thigh and knee axes"
            )
        for link, what in zip(links, ("thigh", "calf"), strict=True):
            bend = math.acos(float(np.clip(-link[2] / max(np.linalg.norm(link), 1e-9), -1, 1)))
            if bend > BENT_NOTE_RAD:
                self.note(
                    f"{self.where}: {m.joint(js[0]).name}'s leg: the {what} is {math.degrees(bend):.1f} deg "
                    "from straight down at zero angles; the builtin model of the description hangs it straight "
                    "(the file's own model, --model, is exact)"
                )
        hip, thigh, calf = (self.subtree(int(m.jnt_bodyid[j])) for j in js)
        foot_body = int(m.geom_bodyid[foot_geom])
        foot = self.subtree(foot_body) if foot_body != int(m.jnt_bodyid[js[2]]) else set()
        masses = [self.mass(hip - thigh), self.mass(thigh - calf), self.mass(calf - foot), self.mass(foot)]
        if not foot and masses[2] > 2 * NOMINAL_MASS:  # the foot is part of the calf body: split off a nominal mass
            masses[2:] = [masses[2] - NOMINAL_MASS, NOMINAL_MASS]  # (the leg's total mass is unchanged)
        for i, what in enumerate(("hip", "thigh", "calf", "foot")):
            if masses[i] <= 0:
                masses[i] = NOMINAL_MASS
                if what != "foot":
                    self.note(f"{self.where}: {m.joint(js[0]).name}'s leg has no {what} mass; {NOMINAL_MASS} kg used")
        r = lambda v: [round(float(x), 6) for x in v]  # noqa: E731
        return {
            "origin": r(a[0]),
            "hip_to_thigh": r(offset),
            "thigh_length": round(float(np.linalg.norm(links[0])), 6),
            "calf_length": round(float(np.linalg.norm(links[1])), 6),
            "foot_radius": round(float(m.geom_size[foot_geom][0]), 6),
            "hip_mass": round(masses[0], 6),
            "thigh_mass": round(masses[1], 6),
            "calf_mass": round(masses[2], 6),
            "foot_mass": round(masses[3], 6),
        }

    def foot(self, knee: int) -> int:
        m = self.m
        below = self.subtree(int(m.jnt_bodyid[knee]))
        sphere = mujoco.mjtGeom.mjGEOM_SPHERE
        spheres = [
            g
            for g in range(m.ngeom)
            if m.geom_bodyid[g] in below and m.geom_type[g] == sphere and (m.geom_contype[g] or m.geom_conaffinity[g])
        ]
        if not spheres:
            raise DescriptionError(
                f"{self.where}: no colliding sphere geom (the foot) below joint {m.joint(knee).name}"
            )
        return max(spheres, key=lambda g: float(np.linalg.norm(self.d.geom_xpos[g] - self.d.xanchor[knee])))

    def mass(self, bodies: set[int]) -> float:
        return float(sum(self.m.body_mass[b] for b in bodies))

    def trunk_fields(self, leg_bodies: set[int]) -> dict:
        m, d = self.m, self.d
        bodies = sorted(self.subtree(self.trunk) - leg_bodies)
        mass = self.mass(set(bodies))
        com = sum(m.body_mass[b] * d.xipos[b] for b in bodies) / mass
        inertia = np.zeros((3, 3))
        for b in bodies:
            rot = d.ximat[b].reshape(3, 3)
            rvec = d.xipos[b] - com
            inertia += rot @ np.diag(m.body_inertia[b]) @ rot.T + m.body_mass[b] * (
                rvec @ rvec * np.eye(3) - np.outer(rvec, rvec)
            )
        rt = d.xmat[self.trunk].reshape(3, 3)
        inertia = rt.T @ inertia @ rt
        off = np.max(np.abs(inertia - np.diag(np.diag(inertia))))
        if off > 0.05 * np.max(np.diag(inertia)):
            self.note(
                f"{self.where}: the trunk inertia has off-diagonal terms up to {off:.4g} kg m^2 in trunk axes; "
                "the description keeps the diagonal"
            )
        imu = [s for s in range(m.nsite) if m.site(s).name == "imu"]
        imu_pos = self.local(d.site_xpos[imu[0]]) if imu else np.zeros(3)
        if not imu:
            self.note(f"{self.where}: no site 'imu'; trunk.imu_pos = [0, 0, 0] (the trunk origin)")
        r = lambda v: [round(float(x), 6) for x in v]  # noqa: E731
        return {
            "size": r(self.trunk_size(bodies)),
            "mass": round(mass, 6),
            "inertia": r(np.diag(inertia)),
            "com": r(self.local(com)),
            "imu_pos": r(imu_pos),
        }

    def trunk_size(self, bodies: list[int]) -> np.ndarray:
        m, d = self.m, self.d
        geoms = [
            g for g in range(m.ngeom) if m.geom_bodyid[g] in bodies and (m.geom_contype[g] or m.geom_conaffinity[g])
        ]
        boxes = [g for g in geoms if m.geom_bodyid[g] == self.trunk and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]
        if boxes:
            return 2 * m.geom_size[max(boxes, key=lambda g: float(np.prod(m.geom_size[g])))]
        if not geoms:
            raise DescriptionError(f"{self.where}: the trunk has no colliding geometry (its size is not known)")
        pts = []
        for g in geoms:  # the corners of each geom's own bounding box, in trunk coordinates
            c, h = m.geom_aabb[g][:3], m.geom_aabb[g][3:]
            rot = d.geom_xmat[g].reshape(3, 3)
            for s in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3):
                pts.append(self.local(d.geom_xpos[g] + rot @ (c + s * h)))
        return 2 * np.max(np.abs(np.array(pts)), axis=0)  # the description's box is centred on the trunk origin

    def range(self, j: int) -> list[float]:
        if not self.m.jnt_limited[j]:
            raise DescriptionError(
                f"{self.where}: joint {self.m.joint(j).name} has no range; the description needs joint limits"
            )
        return [round(float(v), 6) for v in self.m.jnt_range[j]]

    def joint_type(self, js: list[int], torque_limit, velocity_limit) -> dict:
        m = self.m
        dofs = [int(m.jnt_dofadr[j]) for j in js]
        axes = np.array([self.local(self.d.xaxis[j] + self.d.xpos[self.trunk]) for j in js])
        if np.max(np.abs(axes - axes[0])) > 1e-6:
            raise DescriptionError(
                f"{self.where}: joints {[m.joint(j).name for j in js]} have different axes "
                f"{axes.round(4).tolist()}; the description takes one axis per joint kind"
            )
        found = [self.torque(j) for j in js]
        missing = [m.joint(j).name for j, t in zip(js, found, strict=True) if t is None]
        if missing and torque_limit is None:
            raise DescriptionError(
                f"{self.where}: no torque limit for {', '.join(missing)} (no actuator force "
                "range in the model): give --torque-limit N_M"
            )
        limits = [float(torque_limit if t is None else t) for t in found]
        if max(limits) - min(limits) > 1e-9:
            self.note(
                f"{self.where}: torque limits of {[m.joint(j).name for j in js]} differ ({limits}); the lowest "
                "is used for all"
            )
        for field, arr in (
            ("armature", m.dof_armature),
            ("damping", m.dof_damping),
            ("frictionloss", m.dof_frictionloss),
        ):
            if np.ptp(arr[dofs]) > 1e-12:
                self.note(f"{self.where}: {field} differs between {[m.joint(j).name for j in js]}; the first is used")
        ax = axes[0] / np.linalg.norm(axes[0])
        return {
            "axis": [round(float(v), 6) for v in ax],
            "range": self.range(js[0]),
            "torque_limit": round(min(limits), 6),
            "velocity_limit": float(velocity_limit),
            "armature": round(float(m.dof_armature[dofs[0]]), 6),
            "damping": round(float(m.dof_damping[dofs[0]]), 6),
            "frictionloss": round(float(m.dof_frictionloss[dofs[0]]), 6),
        }

    def torque(self, j: int) -> float | None:
        """The largest torque the model's actuators (or the joint's actuator force range) allow on joint ``j``."""
        m = self.m
        for a in range(m.nu):
            if m.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT or m.actuator_trnid[a, 0] != j:
                continue
            if m.actuator_forcelimited[a]:
                return float(np.max(np.abs(m.actuator_forcerange[a])))
            motor = m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE and m.actuator_gaintype[a] == 0
            if motor and m.actuator_ctrllimited[a]:
                gain = abs(m.actuator_gear[a, 0]) * m.actuator_gainprm[a, 0]
                return float(np.max(np.abs(m.actuator_ctrlrange[a])) * gain)
        if m.jnt_actfrclimited[j]:
            return float(np.max(np.abs(m.jnt_actfrcrange[j])))
        return None

    def default_pose(self, legs: list[list[int]], pose, right: list[bool]) -> list[np.ndarray]:
        m, n = self.m, len(legs)
        if pose is not None:
            pose = [float(v) for v in pose]
            if len(pose) == 3:
                return [np.array([-pose[0] if r else pose[0], pose[1], pose[2]]) for r in right]
            if len(pose) != 3 * n:
                raise DescriptionError(f"--pose takes 3 numbers (every leg) or {3 * n} (3 per leg), got {len(pose)}")
            return [np.array(pose[3 * i : 3 * i + 3]) for i in range(n)]
        if m.nkey == 0:
            raise DescriptionError(
                f"{self.where}: no keyframe to take the default pose from: give --pose ABDUCTION,THIGH,KNEE"
            )
        keys = [k for k in range(m.nkey) if m.key(k).name == "home"] or [0]
        qpos = m.key_qpos[keys[0]]
        out = [np.array([qpos[m.jnt_qposadr[j]] for j in js]) for js in legs]
        for js, q in zip(legs, out, strict=True):
            for j, v in zip(js, q, strict=True):
                lo, hi = m.jnt_range[j]
                if m.jnt_limited[j] and not lo <= v <= hi:
                    raise DescriptionError(
                        f"{self.where}: keyframe {m.key(keys[0]).name or 0}: {m.joint(j).name} = "
                        f"{v} is outside its range {[lo, hi]}; give --pose"
                    )
        return out

    def action_ranges(self, kinds, ranges, q, defaults) -> dict:
        out = {}
        for i, k in enumerate(kinds):
            same = [p[i] for p in defaults if i == 0 or np.sign(p[i]) == np.sign(q[i])]
            lo_w, hi_w = ACTION_SPAN[i]
            if i == 2 and q[i] > 0:  # a knee that bends positive flexes upward
                lo_w, hi_w = hi_w, lo_w
            t_lo, t_hi = target_bounds(np.array(ranges[k][0]), np.array(ranges[k][1]))
            t_lo, t_hi = t_lo + CLEAR, t_hi - CLEAR
            lo, hi = max(min(same) - lo_w, float(t_lo)), min(max(same) + hi_w, float(t_hi))
            out[k] = [math.ceil(lo * 1e4 - 1e-6) / 1e4, math.floor(hi * 1e4 + 1e-6) / 1e4]  # 4 decimals, inside
        return out

    def stand_height(self, legs, defaults, geo) -> float:
        """Kinematic estimate (the feet's lowest point at the default pose), replaced by the measured stand."""
        d = mujoco.MjData(self.m)
        d.qpos[:] = self.d.qpos
        for js, q in zip(legs, defaults, strict=True):
            for j, v in zip(js, q, strict=True):
                d.qpos[self.m.jnt_qposadr[j]] = v
        mujoco.mj_kinematics(self.m, d)
        low = min(float(d.geom_xpos[self.foot(js[2])][2]) - g["foot_radius"] for js, g in zip(legs, geo, strict=True))
        return max(-low, 0.05)


def name_pattern(names: list[list[str]], where: str) -> tuple[str, list[str], list[str]]:
    """``joint_name_format``, leg names and kind names that spell every joint name (split at ``_``)."""
    toks = [[n.split("_") for n in leg] for leg in names]
    width = {len(t) for leg in toks for t in leg}
    fail = DescriptionError(
        f"{where}: joint names {[n for leg in names for n in leg]} do not follow one pattern "
        "<leg>_<kind>[_suffix] (e.g. FR_hip_joint); rename them in the model"
    )
    if len(width) != 1:
        raise fail
    role: list[str | None] = []
    for p in range(width.pop()):
        v = [[t[p] for t in leg] for leg in toks]
        by_leg = all(len(set(row)) == 1 for row in v)
        by_kind = all(row == v[0] for row in v)
        role.append("const" if by_leg and by_kind else "leg" if by_leg else "kind" if by_kind else None)
    if None in role or "leg" not in role or "kind" not in role:
        raise fail
    for r in ("leg", "kind"):
        idx = [i for i, x in enumerate(role) if x == r]
        if idx != list(range(idx[0], idx[-1] + 1)):
            raise fail
    parts, seen = [], set()
    for p, what in enumerate(role):
        if what == "const":
            parts.append(toks[0][0][p].replace("{", "{{").replace("}", "}}"))
        elif what not in seen:
            seen.add(what)
            parts.append("{leg}" if what == "leg" else "{joint}")
    li = [i for i, x in enumerate(role) if x == "leg"]
    ki = [i for i, x in enumerate(role) if x == "kind"]
    legs = ["_".join(leg[0][i] for i in li) for leg in toks]
    kinds = ["_".join(toks[0][k][i] for i in ki) for k in range(3)]
    fmt = "_".join(parts)
    if len(set(legs)) != len(legs) or len(set(kinds)) != 3:
        raise fail
    return fmt, legs, kinds
