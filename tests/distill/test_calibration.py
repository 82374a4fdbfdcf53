"""Command calibration across joint damping (``--calibrate-commands``): the gains come from measured tracking, a
calibrated label is the teacher's action for the scaled (and clipped) command in every history frame, the rollouts
label each env at its own damping, and bad input is one line, exit 2, nothing written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import unilegs.training.distill as distill_module
from unilegs.contract import COMMAND_SCALE, ObservationLayout
from unilegs.robot import load_robot
from unilegs.training.calibration import CalibratedTeacher, calibration_gains, command_ratios
from unilegs.training.cli import train_main
from unilegs.training.distill import DampingSplitTeacher, load_labeller, rollout_pairs
from unilegs.training.distill_cli import calibrations
from unilegs.training.evaluate import eval_config, load_teacher

TEACHERS = Path(__file__).resolve().parents[2] / "models" / "teachers"
A1_AGILE, ALIENGO = TEACHERS / "a1-agile" / "model_1216.pt", TEACHERS / "aliengo" / "model_1399.pt"


def test_gains_aim_at_the_nominal_damping_or_at_the_command():
    ratios = np.array([[1.2, 1.5, 1.2], [1.0, 0.75, 0.6], [0.2, 6.0, 1.2]])
    nominal = calibration_gains(ratios, "nominal")
    assert np.allclose(nominal[0], 1.0) and np.allclose(nominal[1], [1.2, 2.0, 2.0])
    assert np.allclose(nominal[2], [3.0, 1.0 / 3.0, 1.0])  # bounded to 1/3-3
    assert np.allclose(calibration_gains(ratios, "command")[1], [1.0, 1 / 0.75, 1 / 0.6])
    with pytest.raises(ValueError, match="0.010 of its wz command at damping 2.00 N m s/rad"):
        calibration_gains(np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 0.01]]), dampings=np.array([0.1, 2.0]))
    with pytest.raises(ValueError, match="unknown calibration reference"):
        calibration_gains(ratios, "teacher")


def test_a_calibrated_label_is_the_teacher_on_the_scaled_command_of_every_frame():
    desc = load_robot("a1")
    layout = ObservationLayout(desc.num_joints)
    seen = []
    teacher = lambda obs: seen.append(obs.copy()) or np.zeros((len(obs), desc.num_joints), np.float32)  # noqa: E731
    cal = CalibratedTeacher(teacher, desc, np.array([2.0, 0.1]), np.array([[1.5, 2.0, 1.4], [1.0, 1.0, 1.0]]))
    obs = np.random.default_rng(0).normal(size=(3, layout.size)).astype(np.float32)
    cmd = layout.slices()["command"]
    frames = obs.reshape(3, layout.history, layout.frame_size)
    frames[:, :, cmd] = np.array([0.5, 0.3, 0.8]) * COMMAND_SCALE
    frames[2, :, cmd] = np.array([0.9, -0.3, -0.8]) * COMMAND_SCALE
    observed = obs.copy()
    cal(obs, np.array([0.1, 1.05, 2.5]))
    assert np.array_equal(obs, observed)  # the observation the rollout stores is not touched
    got = seen[0].reshape(3, layout.history, layout.frame_size)
    sent = got[:, :, cmd] / COMMAND_SCALE
    assert np.allclose(sent[0], [0.5, 0.3, 0.8])  # at the nominal damping: unchanged
    assert np.allclose(sent[1], [0.5 * 1.25, 0.3 * 1.5, 0.8 * 1.2], atol=1e-6)  # halfway: halfway gains
    assert np.allclose(sent[2], [1.0, -0.5, -1.0])  # beyond the table: its last gains, clipped to A1's ranges
    rest = np.ones(layout.frame_size, dtype=bool)
    rest[cmd] = False
    assert np.array_equal(got[:, :, rest], frames[:, :, rest])  # every other term as observed


def test_calibration_passes_the_damping_on_to_a_damping_split():
    desc = load_robot("a1")
    n = desc.num_joints
    split = DampingSplitTeacher(lambda o: np.full((len(o), n), -1.0), lambda o: np.full((len(o), n), 1.0), 1.0)
    cal = CalibratedTeacher(split, desc, np.array([0.1]), np.ones((1, 3)))
    out = cal(np.zeros((2, ObservationLayout(n).size), np.float32), np.array([0.5, 2.0]))
    assert out[:, 0].tolist() == [-1.0, 1.0]


def test_measured_ratios_fall_with_damping_and_calibration_raises_them():
    """A1's teacher on damped joints turns and strafes less than at the nominal damping; asked for the calibrated
    command at the same damping it comes closer to its nominal behaviour."""
    desc, act, _ = load_teacher(A1_AGILE)
    cfg = eval_config("flat")
    ratios = command_ratios(desc, act, cfg, np.array([0.1, 2.5]), episodes=2, seconds=5.0)
    assert (ratios[1, 1:] < 0.85 * ratios[0, 1:]).all(), ratios
    gains = calibration_gains(ratios, "nominal")
    cal = CalibratedTeacher(act, desc, np.array([0.1, 2.5]), gains)
    after = command_ratios(desc, cal, cfg, np.array([2.5]), episodes=2, seconds=5.0)
    assert (after[0, 1:] > ratios[1, 1:] + 0.1).all(), (ratios, after)


def test_a_split_teacher_is_measured_on_both_sides_of_its_split():
    from unilegs.training.calibration import _range_points

    split = DampingSplitTeacher(None, None, 1.0)
    jd = {"enabled": True, "range": [0.1, 2.5]}
    assert _range_points(jd, split, 5) == pytest.approx([0.1, 0.7, 0.999, 1.0, 1.3, 1.9, 2.5])
    assert _range_points(jd, object(), 3) == pytest.approx([0.1, 1.3, 2.5])


def test_collect_calibrates_the_teacher_over_its_envs_damping(capsys):
    desc, labeller, cfg = load_labeller(str(A1_AGILE), calibrate="nominal")
    assert isinstance(labeller, CalibratedTeacher)
    lo, hi = cfg["randomization"]["joint_damping"]["range"]
    assert labeller.dampings[0] == pytest.approx(0.01) and labeller.dampings[-1] == hi and lo in labeller.dampings
    assert (labeller.gains[-1, 1:] > 1.2).all()  # strafe and turn are raised at the top of the range
    assert "calibration a1 (nominal): damping 2.50" in capsys.readouterr().out
    data = rollout_pairs(desc, labeller, labeller, 16, 4, 0, distill_module.env_config_of(cfg))
    assert data.actions.shape == (16, desc.num_joints) and np.isfinite(data.actions).all()
    _, flat, _ = load_labeller(str(ALIENGO), calibrate="nominal")  # its env draws no damping: nothing to correct
    assert not isinstance(flat, CalibratedTeacher)


def test_a_robots_own_reference_overrides_the_bare_one():
    assert calibrations([]) == {}
    assert calibrations(["a1=command", "nominal"]) == {
        "a1": "command",
        "aliengo": "nominal",
        "anymal": "nominal",
        "hexapod": "nominal",
        "octopod": "nominal",
    }
    assert calibrations(["a1=command", "anymal=nominal"]) == {"a1": "command", "anymal": "nominal"}
    with pytest.raises(ValueError, match="a1 is given twice"):
        calibrations(["a1=command", "a1=nominal"])


@pytest.mark.parametrize(
    "cmd, extra, says",
    [
        (["collect"], ["--teacher", f"aliengo={ALIENGO}", "--calibrate-commands", "command"], "cannot be calibrated"),
        (["collect"], ["--teacher", f"a1={A1_AGILE}", "--calibrate-commands", "anymal=nominal"], "has no teacher"),
        (["collect"], ["--teacher", f"a1={A1_AGILE}", *["--calibrate-commands", "a1=nominal"] * 2], "given twice"),
        (
            ["collect"],
            ["--teacher", f"a1={A1_AGILE}", "--calibrate-commands", "nominal", "--calibrate-commands", "command"],
            "one bare",
        ),
        (["collect"], ["--teacher", f"a1={A1_AGILE}", "--calibrate-commands", "exact"], "one of command, nominal"),
        (["collect"], ["--teacher", f"a1={A1_AGILE}", "--calibrate-commands", "go2=nominal"], "not a training robot"),
        (["collect"], ["--teacher", f"a1={A1_AGILE}", *["--calibrate-commands", "nominal"] * 2], "one bare"),
        (["student", "--kind", "mlp"], ["--teacher", f"a1={A1_AGILE}", "--calibrate-commands", "nominal"], "--dagger"),
    ],
)
def test_bad_calibration_is_one_line_and_writes_nothing(tmp_path, capsys, monkeypatch, cmd, extra, says):
    ran = []
    monkeypatch.setattr(distill_module, "collect", lambda *a, **k: ran.append(a))
    out = tmp_path / "pairs"
    where = ["--out", str(out)] if cmd == ["collect"] else ["--data", str(tmp_path), "--out", str(out / "s.pt")]
    assert train_main([*cmd, "--teachers", str(tmp_path / "none"), *extra, *where]) == 2
    err = capsys.readouterr().err.strip().splitlines()  # a note on the robots without teachers, then the error
    assert says in err[-1] and all(line.startswith("unilegs-train ") for line in err), err
    assert not ran and not out.exists()
