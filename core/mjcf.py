"""MuJoCo models from a robot description, built with ``mujoco.MjSpec`` (no XML templates).

One builder serves training (``mujoco.batch``) and the sim HAL, so both simulate the same robot:

* a free-floating trunk body ``base`` (box collision geometry, the description's mass and inertia) with an ``imu`` site;
* per leg the bodies ``{leg}_hip``, ``{leg}_thigh``, ``{leg}_calf``, hinge joints named as in the description, capsule
  links, a sphere foot geom and site ``{leg}_foot`` with a touch sensor ``{leg}_foot_touch``;
* one torque ``motor`` actuator per joint (named like the joint, limited to the torque limit): the PD law runs in our
  code
  at every physics step, exactly as a motor driver runs it (``unilegs.contract.pd_torque``);
* sensors ``imu_quat`` (framequat), ``imu_gyro``, ``imu_acc`` at the IMU site;
* a flat floor by default or a height field on request; physics at the description's rate (200 Hz);
* a keyframe ``home``: the trunk at its standing height in the default pose.

Only feet, trunk and (optionally) knees collide, and only with the ground: the cheapest contact set that still lets a
fallen robot be detected, which is what makes thousands of CPU environment steps per second possible.

``load_menagerie_model`` loads the same robot from MuJoCo Menagerie instead, swaps its actuators for the same torque
motors (joints mapped by name, never by index) and adds the same sensors.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from unilegs.robot import DescriptionError, LegSpec, RobotDescription

FLOOR_FRICTION = (1.0, 0.005, 0.0001)
# The ground's contact time constant, in physics steps: 2 is the stiffest MuJoCo integrates stably (its own floor).
# At MuJoCo's default 0.02 s (4 steps at 200 Hz) a walking robot's feet sank 1.5-3 cm, deeper than a 2.2 cm foot
# sphere; on a height field the sphere then met the side faces of its prisms, got contact normals pointing sideways
# and sank through the ground: the flat Go2 teacher fell on every height-field tile, flat ones included
# (tests/training/test_terrain_contact.py). At 2 steps the feet stay above their centre.
FLOOR_TIMECONST_STEPS = 2


@dataclass(frozen=True)
class HeightField:
    """A terrain height field: ``heights`` (nrow, ncol) in metres on a square of ``size`` metres, centred at the origin.

    Row index runs along y, column index along x (MuJoCo's convention).
    """

    heights: np.ndarray
    size: float

    @property
    def max_height(self) -> float:
        return float(max(np.max(self.heights) - min(np.min(self.heights), 0.0), 1e-3))


def _capsule_inertia(mass: float, length: float, radius: float) -> list[float]:
    """Diagonal inertia of a rod along z: a good enough link model when only the mass is published."""
    perp = mass * (3 * radius**2 + length**2) / 12.0
    return [perp, perp, 0.5 * mass * radius**2]


def _add_floor(spec: mujoco.MjSpec, terrain: HeightField | None) -> None:
    world = spec.worldbody
    solref = [FLOOR_TIMECONST_STEPS * spec.option.timestep, 1.0]
    common = dict(contype=1, conaffinity=0, condim=3, friction=FLOOR_FRICTION, priority=1, solref=solref)
    if terrain is None:
        world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], **common)
        return
    h = np.asarray(terrain.heights, dtype=np.float64)
    lo = min(float(h.min()), 0.0)
    zmax = terrain.max_height
    half = terrain.size / 2.0
    spec.add_hfield(
        name="terrain",
        size=[half, half, zmax, 0.1],
        nrow=h.shape[0],
        ncol=h.shape[1],
        userdata=((h - lo) / zmax).ravel().tolist(),
    )
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="terrain", pos=[0, 0, lo], **common)


def _add_leg(base: mujoco.MjsBody, leg: LegSpec, knee_collision: bool) -> None:
    hip_j, thigh_j, calf_j = leg.joints
    link_r = 0.25 * leg.foot_radius + 0.01

    def joint(body: mujoco.MjsBody, j) -> None:
        body.add_joint(
            name=j.name,
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=list(j.axis),
            range=[j.lower, j.upper],
            armature=j.armature,
            damping=j.damping,
            frictionloss=j.frictionloss,
        )

    hip = base.add_body(name=f"{leg.name}_hip", pos=list(leg.origin))
    hip.mass, hip.inertia, hip.ipos = leg.hip_mass, [2 / 5 * leg.hip_mass * 0.04**2] * 3, [0, 0, 0]
    hip.explicitinertial = True
    joint(hip, hip_j)
    hip.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.04, 0.02],
        quat=[0.7071068, 0, 0.7071068, 0],
        contype=0,
        conaffinity=0,
        group=1,
        mass=0,
    )

    thigh = hip.add_body(name=f"{leg.name}_thigh", pos=list(leg.hip_to_thigh))
    thigh.mass, thigh.ipos = leg.thigh_mass, [0, 0, -leg.thigh_length / 2]
    thigh.inertia = _capsule_inertia(leg.thigh_mass, leg.thigh_length, link_r)
    thigh.explicitinertial = True
    joint(thigh, thigh_j)
    thigh.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, 0, 0, 0, -leg.thigh_length],
        size=[link_r, 0, 0],
        contype=0,
        conaffinity=0,
        group=1,
        mass=0,
    )

    calf = thigh.add_body(name=f"{leg.name}_calf", pos=[0, 0, -leg.thigh_length])
    m = leg.calf_mass + leg.foot_mass  # the foot is rigidly part of the calf
    calf.mass, calf.ipos = m, [0, 0, -(leg.calf_mass * leg.calf_length / 2 + leg.foot_mass * leg.calf_length) / m]
    calf.inertia = _capsule_inertia(m, leg.calf_length, link_r)
    calf.explicitinertial = True
    joint(calf, calf_j)
    calf.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, 0, 0, 0, -leg.calf_length],
        size=[0.7 * link_r, 0, 0],
        contype=0,
        conaffinity=0,
        group=1,
        mass=0,
    )
    if knee_collision:
        calf.add_geom(
            name=f"{leg.name}_knee",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[link_r, 0, 0],
            contype=0,
            conaffinity=1,
            condim=1,
            mass=0,
        )
    calf.add_geom(
        name=leg.foot_name,
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[leg.foot_radius, 0, 0],
        pos=[0, 0, -leg.calf_length],
        contype=0,
        conaffinity=1,
        condim=3,
        mass=0,
    )
    calf.add_site(name=leg.foot_name, pos=[0, 0, -leg.calf_length], size=[leg.foot_radius * 1.2, 0, 0])


def _add_actuators_and_sensors(
    spec: mujoco.MjSpec, desc: RobotDescription, joint_names: list[str], imu_site: str, foot_sites: list[str] | None
) -> None:
    for name, j in zip(joint_names, desc.joints, strict=True):
        spec.add_actuator(
            name=j.name,
            target=name,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            ctrlrange=[-j.torque_limit, j.torque_limit],
            ctrllimited=True,
        )
    s = mujoco.mjtSensor
    site = mujoco.mjtObj.mjOBJ_SITE
    spec.add_sensor(name="imu_quat", type=s.mjSENS_FRAMEQUAT, objtype=site, objname=imu_site)
    spec.add_sensor(name="imu_gyro", type=s.mjSENS_GYRO, objtype=site, objname=imu_site)
    spec.add_sensor(name="imu_acc", type=s.mjSENS_ACCELEROMETER, objtype=site, objname=imu_site)
    for leg, fs in zip(desc.legs, foot_sites or [], strict=False):
        spec.add_sensor(name=f"{leg.name}_foot_touch", type=s.mjSENS_TOUCH, objtype=site, objname=fs)


def _set_options(spec: mujoco.MjSpec, desc: RobotDescription) -> None:
    spec.option.timestep = 1.0 / desc.physics_hz
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # Enough solver iterations for stable contacts at 200 Hz (Menagerie's MJX scenes ship iterations=1, which blows up
    # under our PD); still far cheaper than MuJoCo's default 100.
    spec.option.iterations = 10
    spec.option.ls_iterations = 20


def home_qpos(
    desc: RobotDescription,
    model: mujoco.MjModel | None = None,
    joint_names: list[str] | None = None,
    height: float | None = None,
) -> np.ndarray:
    """The standing configuration: trunk at ``base_height`` (+ a small drop), joints at the default pose."""
    z = desc.base_height + 0.02 if height is None else height
    if model is None:
        return np.concatenate([[0, 0, z, 1, 0, 0, 0], desc.default_pose])
    qpos = model.qpos0.copy()
    qpos[:7] = [0, 0, z, 1, 0, 0, 0]
    for name, q in zip(joint_names or desc.joint_names, desc.default_pose, strict=True):
        qpos[model.joint(name).qposadr[0]] = q
    return qpos


def build_spec(
    desc: RobotDescription, terrain: HeightField | None = None, knee_collision: bool = True
) -> mujoco.MjSpec:
    """The editable model of a description (compile it with ``.compile()``, or use ``build_model``)."""
    spec = mujoco.MjSpec()
    spec.modelname = desc.name
    spec.compiler.degree = False  # MjSpec defaults to degrees; every angle in a description is in radians
    _set_options(spec, desc)
    spec.worldbody.add_light(name="sun", pos=[0, 0, 3], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    _add_floor(spec, terrain)
    base = spec.worldbody.add_body(name="base", pos=[0, 0, desc.base_height + 0.02])
    base.add_freejoint(name="root")
    base.mass, base.inertia, base.ipos = desc.trunk_mass, list(desc.trunk_inertia), list(desc.trunk_com)
    base.explicitinertial = True
    base.add_geom(
        name="trunk",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[s / 2 for s in desc.trunk_size],
        contype=0,
        conaffinity=1,
        condim=3,
        mass=0,
    )
    base.add_site(name="imu", pos=list(desc.imu_pos))
    for leg in desc.legs:
        _add_leg(base, leg, knee_collision)
    _add_actuators_and_sensors(spec, desc, list(desc.joint_names), "imu", [leg.foot_name for leg in desc.legs])
    spec.add_key(name="home", qpos=home_qpos(desc).tolist())
    return spec


def build_model(
    desc: RobotDescription, terrain: HeightField | None = None, knee_collision: bool = True
) -> mujoco.MjModel:
    """Compile the description's model."""
    return build_spec(desc, terrain, knee_collision).compile()


def _add_foot_site(spec: mujoco.MjSpec, name: str, knee: str) -> None:
    """A site at the centre of the foot: the colliding sphere below joint ``knee`` farthest from its body's origin
    (a model file without our foot sites; the training env reads feet there). None found: left without one."""
    body = next((b for b in spec.bodies if any(j.name == knee for j in b.joints)), None)
    spheres: list[tuple[float, mujoco.MjsBody, list[float]]] = []
    stack, offset = ([(body, np.zeros(3))] if body is not None else []), None
    while stack:
        b, offset = stack.pop()
        for g in b.geoms:
            if g.type == mujoco.mjtGeom.mjGEOM_SPHERE and (g.contype or g.conaffinity):
                spheres.append((float(np.linalg.norm(offset + np.asarray(g.pos))), b, list(g.pos)))
        stack += [(c, offset + np.asarray(c.pos)) for c in b.bodies]  # child frames: position only (rough order)
    if spheres:
        _, b, pos = max(spheres, key=lambda x: x[0])
        b.add_site(name=name, pos=pos, size=[0.01, 0, 0])


def _fit_our_interfaces(
    spec: mujoco.MjSpec, desc: RobotDescription, base: mujoco.MjsBody, joints: list[str], imu: str
) -> mujoco.MjSpec:
    """Give a foreign model our IMU site (where it has none), torque motors and sensors (feet: where it has sites)."""
    if spec.site(imu) is None:
        base.add_site(name=imu, pos=list(desc.imu_pos))
    foot_sites = [leg.foot_name for leg in desc.legs]
    for leg, knee in zip(desc.legs, joints[2::3], strict=False):
        if spec.site(leg.foot_name) is None:
            _add_foot_site(spec, leg.foot_name, knee)
    feet = foot_sites if all(spec.site(s) is not None for s in foot_sites) else None
    _add_actuators_and_sensors(spec, desc, joints, imu, feet)
    return spec


def load_menagerie_spec(desc: RobotDescription) -> tuple[mujoco.MjSpec, list[str]]:
    """The description's robot from MuJoCo Menagerie, with our motors and sensors; returns (spec, joint names).

    The returned joint names are the Menagerie joint for each description joint, in description order.
    """
    if desc.menagerie is None:
        raise DescriptionError(f"robot {desc.name!r} has no [menagerie] table: no Menagerie model is known for it")
    import mujoco_menagerie

    m = desc.menagerie
    try:
        spec = mujoco_menagerie.get(m["robot"]).spec(m["entry"])
    except mujoco_menagerie.MenagerieError as e:
        raise DescriptionError(f"cannot load Menagerie model {m['robot']}/{m['entry']}: {e}") from e
    joints = [m["joint_format"].format(leg=j.leg, joint=j.kind) for j in desc.joints]
    have = {j.name for j in spec.joints}
    missing = [n for n in joints if n not in have]
    if missing:
        raise DescriptionError(f"Menagerie model {m['robot']} lacks joints {missing}; it has {sorted(have)}")
    for act in list(spec.actuators):  # its position servos would fight our PD: replace them with torque motors
        spec.delete(act)
    for sens in list(spec.sensors):
        spec.delete(sens)
    for key in list(spec.keys):
        spec.delete(key)
    _set_options(spec, desc)
    base = spec.body(m["base_body"])
    if base is None:
        raise DescriptionError(f"Menagerie model {m['robot']} has no body {m['base_body']!r}")
    imu = m["imu_site"]
    return _fit_our_interfaces(spec, desc, base, joints, imu), joints


def load_menagerie_model(desc: RobotDescription) -> tuple[mujoco.MjModel, list[str]]:
    """Compiled Menagerie model plus the Menagerie joint name of each description joint."""
    spec, joints = load_menagerie_spec(desc)
    return spec.compile(), joints


# ---- any MJCF by path ------------------------------------------------------------------------------------------------
def _stderr_note(text: str) -> None:
    import sys

    print(f"unilegs: {text}", file=sys.stderr)


def read_spec(path, note=_stderr_note) -> mujoco.MjSpec:
    """An MJCF (or URDF, through MuJoCo's own parser) file as an editable spec, with a one-line ``DescriptionError``
    for a file that is missing or not a model. Mesh files that are absent are dropped with the geoms using them, with
    a ``note``: published robot files often ship without their visual meshes, and a controller needs none."""
    from pathlib import Path

    p = Path(path)
    if not p.is_file():
        raise DescriptionError(f"model file not found: {p}")
    if p.suffix.lower() not in (".xml", ".mjcf", ".urdf"):
        raise DescriptionError(f"{p}: not a model file (an MJCF .xml or a .urdf)")
    try:
        spec = mujoco.MjSpec.from_file(str(p))
    except Exception as e:  # mujoco raises ValueError with the parser's multi-line message
        raise DescriptionError(f"{p}: not a MuJoCo model (MJCF or URDF): {_one_line(e)}") from None
    _drop_missing_meshes(spec, p, note)
    return spec


def _one_line(e: Exception) -> str:
    """MuJoCo's multi-line error as one line ("XML parse error 6: Error=... Line number=1: ...")."""
    return " ".join(line.strip() for line in str(e).strip().splitlines()) or type(e).__name__


def _drop_missing_meshes(spec: mujoco.MjSpec, path, note) -> None:
    from pathlib import Path

    base = Path(spec.modelfiledir or Path(path).parent) / (spec.meshdir or "")
    gone = {
        m.name: m.file
        for m in spec.meshes
        if m.file and not (Path(m.file) if Path(m.file).is_absolute() else base / m.file).is_file()
    }
    if not gone:
        return
    geoms = [g for g in spec.geoms if g.meshname in gone]
    colliding = sum(1 for g in geoms if g.contype or g.conaffinity)
    for g in geoms:
        spec.delete(g)
    for m in [m for m in spec.meshes if m.name in gone]:
        spec.delete(m)
    extra = f", {colliding} of them colliding (contacts change)" if colliding else ""
    note(
        f"{path}: {len(gone)} mesh file(s) not found (e.g. {next(iter(gone.values()))}): dropped them and the "
        f"{len(geoms)} geom(s) that use them{extra}"
    )


def free_body(spec: mujoco.MjSpec, where: str) -> mujoco.MjsBody:
    """The one body with a free joint: the floating trunk."""
    free = [j for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_FREE]
    if len(free) != 1:
        raise DescriptionError(
            f"{where}: {'no' if not free else len(free)} free joint(s); a legged robot needs "
            "exactly one, on its trunk (<freejoint/> in the trunk body)"
        )
    return free[0].parent


def load_mjcf_spec(path, desc: RobotDescription, note=_stderr_note) -> tuple[mujoco.MjSpec, list[str]]:
    """The robot in an MJCF file (a robot or a scene), with our motors and sensors; returns (spec, joint names).

    Joints are mapped by name (the description's names, or its ``[menagerie]`` joint format). The model's own joint
    dynamics (damping, armature, friction, limits), masses and contacts are kept; its actuators are replaced by the
    same torque motors as the builtin model, so our PD runs as on every other model; its sensors and keyframes are
    dropped (ours are added). A file without a ground plane (a robot, not a scene) gets the builtin flat floor.
    """
    return fit_spec(read_spec(path, note), desc, str(path))


def fit_spec(spec: mujoco.MjSpec, desc: RobotDescription, where: str) -> tuple[mujoco.MjSpec, list[str]]:
    """``load_mjcf_spec`` on a spec already read (``where`` names it in errors)."""
    path = where
    base = free_body(spec, where)
    joints = list(desc.joint_names)
    have = {j.name for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_HINGE}
    if not set(joints) <= have and desc.menagerie is not None:
        joints = [desc.menagerie["joint_format"].format(leg=j.leg, joint=j.kind) for j in desc.joints]
    missing = [n for n in joints if n not in have]
    if missing:
        raise DescriptionError(
            f"{path}: no hinge joint(s) {', '.join(missing)} for robot {desc.name}; the model has "
            f"{', '.join(sorted(have)) or 'none'} (joints are mapped by name)"
        )
    for el in list(spec.actuators) + list(spec.sensors) + list(spec.keys):
        spec.delete(el)  # position servos would fight our PD; sensor and keyframe names/sizes are ours to set
    _set_options(spec, desc)
    floors = (mujoco.mjtGeom.mjGEOM_PLANE, mujoco.mjtGeom.mjGEOM_HFIELD)
    if not any(g.type in floors for g in spec.worldbody.geoms):
        _add_floor(spec, None)
    imu = desc.menagerie["imu_site"] if desc.menagerie else "imu"
    return _fit_our_interfaces(spec, desc, base, joints, imu), joints


def load_mjcf_model(path, desc: RobotDescription, note=_stderr_note) -> tuple[mujoco.MjModel, list[str]]:
    """Compiled model of an MJCF file plus its joint name for each description joint (see ``load_mjcf_spec``)."""
    spec, joints = load_mjcf_spec(path, desc, note)
    return compile_spec(spec, str(path)), joints


def load_model(
    desc: RobotDescription, model: str = "builtin", terrain: HeightField | None = None, knee_collision: bool = True
) -> tuple[mujoco.MjModel, list[str]]:
    """The compiled model of ``desc`` and its joint name for each description joint: ``"builtin"`` (built from the
    description, on ``terrain``), ``"menagerie"`` (Menagerie's own file of the robot) or the path of an MJCF file.
    A model file keeps its own joint dynamics; it stands on its own floor, or on a plane added where it has none, or
    with ``terrain`` on that height field instead of its own floor (``replace_floor``)."""
    if model == "builtin":
        return build_model(desc, terrain, knee_collision), list(desc.joint_names)
    spec, joints = load_menagerie_spec(desc) if model == "menagerie" else load_mjcf_spec(model, desc)
    if terrain is not None:
        replace_floor(spec, terrain)
    return compile_spec(spec, str(model)), joints


def replace_floor(spec: mujoco.MjSpec, terrain: HeightField) -> None:
    """The model file's own ground (its planes and height fields in the world body) gives way to ``terrain``, with
    the builtin model's contact settings: a scene's robot walks the training terrain, everything else kept."""
    floors = (mujoco.mjtGeom.mjGEOM_PLANE, mujoco.mjtGeom.mjGEOM_HFIELD)
    old = [g for g in spec.worldbody.geoms if g.type in floors]
    bits = [(g.contype, g.conaffinity) for g in old]
    fields = {g.hfieldname for g in old if g.type == mujoco.mjtGeom.mjGEOM_HFIELD}
    for geom in old:
        spec.delete(geom)
    for hf in [h for h in spec.hfields if h.name in fields]:  # no orphan asset left to clash with ours
        spec.delete(hf)
    _add_floor(spec, terrain)
    floor = spec.geom("floor")
    for contype, conaffinity in bits:  # the file's robot collides with what its own floor was: keep those bits
        floor.contype |= contype
        floor.conaffinity |= conaffinity


def compile_spec(spec: mujoco.MjSpec, where: str) -> mujoco.MjModel:
    """Compile a spec of a floating robot: one-line ``DescriptionError`` on failure or a free joint not first."""
    try:
        model = spec.compile()
    except Exception as e:
        raise DescriptionError(f"{where}: does not compile: {_one_line(e)}") from None
    free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    if not free or model.jnt_qposadr[free[0]] != 0:  # the HAL reads the trunk pose at qpos[0:7]
        raise DescriptionError(f"{where}: the free joint must be the model's first joint (its trunk the first body)")
    return model
