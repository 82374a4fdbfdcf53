"""``--model path/to/robot.xml``: any MJCF by path, joints mapped by name, bad files refused in one line (exit 2)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from tests.conftest import menagerie_available
from unilegs.hal.go2 import emulate_cli
from unilegs.hal.sim import SimRobot
from unilegs.robot import DescriptionError, load_robot
from unilegs.runtime import cli
from unilegs.runtime.achieved import AchievedVelocity

MINI = Path(__file__).resolve().parents[1] / "data" / "mini_quadruped" / "mini_quadruped.xml"


def _go2_scene() -> str:
    import os

    return str(Path(os.environ["MENAGERIE_ROOT"], "unitree_go2", "scene_mjx.xml"))


@pytest.mark.skipif(not menagerie_available(), reason="MENAGERIE_ROOT not set")
def test_a_menagerie_file_by_path_is_the_menagerie_model():
    """The same file by path and through the Menagerie registry: same model (its damping 2 kept), same trajectory."""
    desc = load_robot("go2")
    a, b = SimRobot(desc, "menagerie"), SimRobot(desc, _go2_scene())
    assert a.joint_names == b.joint_names == list(desc.joint_names)
    np.testing.assert_array_equal(b.model.dof_damping[b.vadr], np.full(12, 2.0))  # the file's dynamics, not ours
    for r in (a, b):
        r.command.kp[:], r.command.kd[:], r.command.q[:] = desc.stand_kp, desc.stand_kd, desc.default_pose
        for _ in range(200):
            r.step()
    np.testing.assert_allclose(b.data.qpos[b.qadr], a.data.qpos[a.qadr], atol=1e-9)
    np.testing.assert_allclose(b.data.qpos[:7], a.data.qpos[:7], atol=1e-9)


def test_a_robot_file_without_a_floor_gets_one_and_absent_meshes_are_a_note(capsys, tmp_path):
    from unilegs.robot_cli import main

    assert main(["import", str(MINI), "-o", str(tmp_path / "mini.toml")]) == 0
    capsys.readouterr()
    desc = load_robot(tmp_path / "mini.toml")
    robot = SimRobot(desc, str(MINI))
    err = capsys.readouterr().err
    assert "mesh file(s) not found" in err and "dropped" in err
    assert robot.model.geom("floor").type[0] == mujoco.mjtGeom.mjGEOM_PLANE
    assert robot.model.nu == 12 and all(robot.model.actuator_biastype == 0)  # torque motors, no servo
    np.testing.assert_allclose(robot.model.dof_damping[robot.vadr], 0.1)  # the file's


def _bad_files(tmp_path: Path) -> dict[str, tuple[str, str]]:
    free = tmp_path / "nofree.xml"
    free.write_text(
        MINI.read_text()
        .replace('<freejoint name="root"/>', "")
        .replace('<key name="home" qpos="0 0 0.30 1 0 0 0 ', '<key name="home" qpos="')
    )
    junk = tmp_path / "junk.xml"
    junk.write_text("this is not xml")
    html = tmp_path / "page.xml"
    html.write_text("<html><body>hi</body></html>")
    return {
        "missing": (str(tmp_path / "nope.xml"), "not found"),
        "junk": (str(junk), "not a MuJoCo model"),
        "html": (str(html), "not a MuJoCo model"),
        "toml": (str(Path(__file__)), "not a model file"),
        "no free joint": (str(free), "free joint"),
        "joints missing": (str(MINI), "no hinge joint"),
    }


@pytest.mark.parametrize("case", ["missing", "junk", "html", "toml", "no free joint", "joints missing"])
def test_unilegs_run_refuses_a_bad_model_file_in_one_line(case, tmp_path, capsys, monkeypatch):
    path, words = _bad_files(tmp_path)[case]
    opened = []
    from unilegs.hal.sim import SimHal

    monkeypatch.setattr(SimHal, "open", lambda self: opened.append(True))
    rc = cli.main(["--hal", "sim", "--lockstep", "--duration", "1", "--no-policy", "--model", path])
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.startswith("unilegs-run:")]  # (plus a mesh note for a mesh file)
    assert rc == cli.EXIT_USAGE and not opened
    assert len(lines) == 1 and words in lines[0] and "Traceback" not in err, err


@pytest.mark.parametrize("case", ["missing", "junk", "no free joint", "joints missing"])
def test_the_emulator_refuses_a_bad_model_file_in_one_line(case, tmp_path, capsys):
    path, words = _bad_files(tmp_path)[case]
    rc = emulate_cli.main(["go2", "--model", path, "--duration", "0.1"])
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.startswith("unilegs-emulate:")]
    assert rc == 2 and len(lines) == 1 and words in lines[0] and "Traceback" not in err, err


def test_sim_robot_raises_a_description_error_for_a_bad_file(tmp_path):
    with pytest.raises(DescriptionError, match="not found"):
        SimRobot(load_robot("go2"), str(tmp_path / "nope.xml"))


class _Hal:
    def __init__(self):
        self.v = (0.0, 0.0, 0.0)

    def heading_velocity(self):
        return self.v


class _Rec:
    def __init__(self):
        self.ticks, self.events = 0, []

    def tick(self, t, record):
        self.ticks += 1

    def event(self, t, kind, detail):
        self.events.append(kind)


def test_achieved_velocity_averages_walk_ticks_only_and_passes_everything_on():
    hal, rec = _Hal(), _Rec()
    meter = AchievedVelocity(hal, rec)
    hal.v = (9.0, 9.0, 9.0)
    meter.tick(0.0, {"mode": "STAND", "cmd_vel": (0.5, 0.0, 0.0)})
    for v in ((0.4, 0.1, 0.0), (0.6, -0.1, 0.2)):
        hal.v = v
        meter.tick(0.1, {"mode": "WALK", "cmd_vel": (0.5, 0.0, 0.1)})
    meter.event(0.2, "transition", "WALK->DAMP")
    cmd, got = meter.means()
    np.testing.assert_allclose(cmd, [0.5, 0.0, 0.1])
    np.testing.assert_allclose(got, [0.5, 0.0, 0.1])
    assert rec.ticks == 3 and rec.events == ["transition"]
    assert "achieved vx +0.50" in meter.summary()
    assert AchievedVelocity(hal).means() is None and "no WALK" in AchievedVelocity(hal).summary()
    AchievedVelocity(hal).event(0.0, "fault", "x")  # without a recorder: nothing, no error


def test_unilegs_run_sim_prints_achieved_against_commanded_velocity(capsys):
    """The shipped student on the builtin Go2, 0.5 m/s for 4 s of WALK: the summary says what it achieved."""
    rc = cli.main(["--hal", "sim", "--lockstep", "--duration", "7.5", "--cmd", "0.5,0,0"])
    out = capsys.readouterr().out
    line = [x for x in out.splitlines() if x.strip().startswith("velocity")]
    assert rc == cli.EXIT_OK and len(line) == 1, out
    assert "commanded vx +0.50 vy +0.00" in line[0]
    vx = float(line[0].split("achieved vx ")[1].split()[0])
    assert 0.3 < vx < 0.9, line[0]  # README: 0.59-0.60 m/s over 10 s; the first seconds of WALK accelerate


@pytest.mark.skipif(not menagerie_available(), reason="MENAGERIE_ROOT not set")
def test_the_go2_emulator_takes_a_model_file():
    from unilegs.hal.go2.emulator import Go2Emulator

    emu = Go2Emulator(load_robot("go2"), _go2_scene())  # nothing is served before start()
    np.testing.assert_array_equal(emu.robot.model.dof_damping[emu.robot.vadr], np.full(12, 2.0))


def test_the_rollout_benchmark_refuses_a_bad_model_file_in_one_line(tmp_path):
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[2]
    r = subprocess.run(
        [
            sys.executable,
            str(root / "benchmarks" / "runtime_rollout.py"),
            str(root / "configs" / "policies" / "student_go2.onnx"),
            "--model",
            str(tmp_path / "nope.xml"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and r.stderr.strip().splitlines() == [
        f"runtime_rollout: model file not found: {tmp_path / 'nope.xml'}"
    ], r.stderr
