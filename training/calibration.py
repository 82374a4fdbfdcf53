"""Command calibration of a teacher's labels across leg-joint damping.

Why: on damped joints a teacher reaches a smaller fraction of its command than on the nominal joints (measured:
README, "Menagerie's Go2"), and a student distilled from those labels inherits the slowdown. A
``CalibratedTeacher`` labels an env at damping d with the teacher's action for the command scaled by
``gain(d) = ratio(d_nominal) / ratio(d)`` (``ratio``: achieved / commanded velocity, measured per axis in the
teacher's own env at fixed damping, ``command_ratios``), clipped to the robot's command ranges: at the nominal
damping the labels are unchanged; on damped joints they are what the teacher does when asked for more, which is what
the robot does at the nominal damping for the real command. The student sees the real command, so it learns to ask
for more when its observation history says the joints are damped; its action stays a function of what it observes.
"""

from __future__ import annotations

import numpy as np
import torch

from unilegs.robot import COMMAND_AXES, RobotDescription
from unilegs.training.evaluate import eval_config, fixed_command_env

# one pure command per axis (vx, vy, wz), the sizes the transfer targets are set at
CALIBRATION_COMMANDS = ((0.5, 0.0, 0.0), (0.0, 0.3, 0.0), (0.0, 0.0, 0.8))
MIN_RATIO = 0.05  # below this the teacher does not follow the axis at that damping: no gain can be measured
GAIN_BOUNDS = (1.0 / 3.0, 3.0)
REFERENCES = ("command", "nominal")  # what a calibrated label aims at (``calibration_gains``)


def label(labeller, obs: np.ndarray, damping: np.ndarray) -> np.ndarray:
    """The labeller's actions for ``obs``; one with ``needs_damping`` also gets each env's mean leg-joint damping."""
    return labeller(obs, damping) if getattr(labeller, "needs_damping", False) else labeller(obs)


def command_ratios(
    desc: RobotDescription,
    labeller,
    cfg: dict,
    dampings: np.ndarray,
    episodes: int = 4,
    seconds: float = 8.0,
    warmup_s: float = 2.0,
    seed: int = 0,
) -> np.ndarray:
    """(D, 3) achieved / commanded velocity of ``labeller`` per damping (rows) and axis (vx, vy, wz): flat ground,
    ``cfg``'s env with every randomisation off (``evaluate.eval_config``) but the leg joints' damping fixed at each
    value, ``CALIBRATION_COMMANDS`` held, ``episodes`` envs each, mean over the seconds after ``warmup_s`` (trunk
    velocities in the body frame, as the reward tracks them) of the envs that have not fallen."""
    cmds = np.repeat(np.asarray(CALIBRATION_COMMANDS, dtype=np.float64), episodes, axis=0)
    axis = np.repeat(np.arange(3), episodes)
    out = np.zeros((len(dampings), 3))
    for i, d in enumerate(dampings):
        ecfg = eval_config("flat", base=cfg)
        ecfg["randomization"]["joint_damping"] = {"enabled": True, "range": [float(d), float(d)]}
        env = fixed_command_env(desc, ecfg, cmds, seed=seed)
        obs = env.get_observations()["policy"].numpy()
        damping = np.full(len(cmds), float(d))
        achieved, count = np.zeros(len(cmds)), np.zeros(len(cmds))
        alive = np.ones(len(cmds), dtype=bool)
        warm = int(round(warmup_s / env.dt))
        with torch.inference_mode():
            for step in range(int(round(seconds / env.dt))):
                a = np.asarray(label(labeller, obs, damping), dtype=np.float32)
                o, _, done, extras = env.step(torch.from_numpy(a))
                st = env.last_state
                alive &= ~((done.numpy() > 0) & ~(extras["time_outs"].numpy() > 0))
                vel = np.concatenate([st["lin_vel"][:, :2], st["ang_vel"][:, 2:3]], axis=1)
                if step >= warm:
                    achieved += vel[np.arange(len(cmds)), axis] * alive
                    count += alive
                obs = o["policy"].numpy()
        for k in range(3):
            sel = (axis == k) & (count > 0)
            mean = achieved[sel].sum() / max(count[sel].sum(), 1.0)
            out[i, k] = mean / CALIBRATION_COMMANDS[k][k] if sel.any() else np.nan
    return out


def calibration_gains(ratios: np.ndarray, reference: str = "command", dampings: np.ndarray | None = None) -> np.ndarray:
    """(D, 3) command gains from ``command_ratios`` whose first row is the nominal damping, bounded to
    ``GAIN_BOUNDS``: ``reference`` "command", 1 / ratio(d) (the label's command is the one the teacher reaches the real
    command with); "nominal", ratio(nominal) / ratio(d) (labels at the nominal damping unchanged). A ``ValueError``
    naming the axis and damping (``dampings``, the rows') where the teacher does not move."""
    if reference not in REFERENCES:
        raise ValueError(f"unknown calibration reference {reference!r}; choose one of {', '.join(REFERENCES)}")
    bad = ~np.isfinite(ratios) | (ratios < MIN_RATIO)
    if bad.any():
        i, k = np.argwhere(bad)[0]
        where = f"damping {dampings[i]:.2f} N m s/rad" if dampings is not None else f"calibration row {i}"
        raise ValueError(
            f"the teacher reaches {ratios[i, k]:.3f} of its {COMMAND_AXES[k]} command at {where} "
            f"(below {MIN_RATIO}): it cannot be calibrated there"
        )
    ref = ratios[:1] if reference == "nominal" else np.ones((1, 3))
    return np.clip(ref / ratios, *GAIN_BOUNDS)


class CalibratedTeacher:
    """``labeller`` given, per env, its command scaled by the gain at that env's leg-joint damping (linear between the
    measured dampings, constant beyond them) and clipped to the robot description's command ranges (module docstring).
    Those can be wider than the ranges the teacher trained on (the cpu preset narrows wz to +-0.8): at the edge of its
    range a teacher is asked for more than it practised (the README says what that was measured to give)."""

    needs_damping = True

    def __init__(self, labeller, desc: RobotDescription, dampings: np.ndarray, gains: np.ndarray) -> None:
        from unilegs.contract import COMMAND_SCALE, ObservationLayout

        layout = ObservationLayout(desc.num_joints)
        self.labeller, self.history, self.frame = labeller, layout.history, layout.frame_size
        self.command = layout.slices()["command"]
        self.scale = np.asarray(COMMAND_SCALE, dtype=np.float64)
        lo, hi = desc.command_bounds
        self.lo, self.hi = lo * self.scale, hi * self.scale  # in observation units
        order = np.argsort(dampings)
        self.dampings, self.gains = np.asarray(dampings, dtype=np.float64)[order], np.asarray(gains)[order]

    def gains_at(self, damping: np.ndarray) -> np.ndarray:
        """(N, 3) command gains at each env's mean leg-joint damping."""
        d = np.asarray(damping, dtype=np.float64)
        return np.stack([np.interp(d, self.dampings, self.gains[:, k]) for k in range(3)], axis=1)

    def __call__(self, obs: np.ndarray, damping: np.ndarray) -> np.ndarray:
        frames = np.array(obs, dtype=np.float32).reshape(len(obs), self.history, self.frame)
        cmd = frames[:, :, self.command] * self.gains_at(damping)[:, None, :]
        frames[:, :, self.command] = np.clip(cmd, self.lo, self.hi)
        return label(self.labeller, frames.reshape(len(obs), -1), damping)


def _range_points(jd: dict, labeller, points: int) -> list[float]:
    """The dampings measured across an env's ``[randomization.joint_damping]`` range: ``points`` evenly spaced (also
    for a "log_uniform" draw: the measured ratios change smoothly with damping), and for a ``DampingSplitTeacher``
    both sides of its split, so no interpolation interval mixes the two teachers."""
    lo, hi = (float(v) for v in jd["range"])
    out = [float(x) for x in np.linspace(lo, hi, points)]
    above = getattr(labeller, "above", None)
    if above is not None and lo < above < hi:
        out += [above - 1e-3, above]
    return sorted(out)


def calibrate(
    desc: RobotDescription, labeller, cfg: dict, reference: str = "command", points: int = 5, log=print
) -> CalibratedTeacher | None:
    """``labeller`` calibrated (``calibration_gains``' ``reference``) at the robot's nominal damping and, when its env
    ``cfg`` draws joint damping, at dampings across that range (``_range_points``); the measured table goes to
    ``log``. None when there is nothing to correct: "nominal" on an env that draws no damping. The nominal damping is
    the description's, where the builtin robot and Table III run, even when the env never draws it (A1: 0.01 against
    0.1-2.5)."""
    jd = cfg.get("randomization", {}).get("joint_damping", {})
    nominal = float(np.mean([j.damping for j in desc.joints]))
    if not jd.get("enabled") and reference == "nominal":
        log(f"calibration {desc.name}: its env draws no joint damping; labels unchanged")
        return None
    dampings = np.array([nominal, *(_range_points(jd, labeller, points) if jd.get("enabled") else [])])
    _, first = np.unique(np.round(dampings, 6), return_index=True)
    dampings = dampings[np.sort(first)]  # the nominal first (the "nominal" reference), each damping once
    ratios = command_ratios(desc, labeller, cfg, dampings)
    gains = calibration_gains(ratios, reference, dampings)
    for d, r, g in zip(dampings, ratios, gains, strict=True):
        log(
            f"calibration {desc.name} ({reference}): damping {d:.2f}  achieved/commanded "
            + " ".join(f"{a} {x:.3f}" for a, x in zip(COMMAND_AXES, r, strict=True))
            + "  gain "
            + " ".join(f"{x:.2f}" for x in g)
        )
    return CalibratedTeacher(labeller, desc, dampings, gains)
