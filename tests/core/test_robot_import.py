"""``unilegs-robot import`` / ``check``: a description derived from a model file, and its bad input."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import menagerie_available
from unilegs.robot import load_robot
from unilegs.robot_cli import EXIT_USAGE, main
from unilegs.robot_import import name_pattern

MINI = Path(__file__).resolve().parents[1] / "data" / "mini_quadruped" / "mini_quadruped.xml"


def _import(tmp_path: Path, model, *extra: str) -> Path:
    out = tmp_path / "robot.toml"
    assert main(["import", str(model), "-o", str(out), *extra]) == 0
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask  # an ordinary file, not mkstemp's private 0600
    return out


@pytest.mark.skipif(not menagerie_available(), reason="MENAGERIE_ROOT not set")
def test_importing_menagerie_go2_reproduces_the_kinematics_of_go2_toml(tmp_path):
    """Tolerances: lengths and positions 0.1 mm (calf 1 mm: Menagerie's foot sits 2 mm behind the knee line),
    axes and ranges exact to the file's 4-5 digits; trunk and hip/thigh masses 1 g, trunk inertia 0.5 %. Not
    compared, because the two sources differ: calf + foot mass (Menagerie 0.241 kg, go2.toml's URDF 0.194), torque
    limits (Menagerie's MJX file 24 N m on every joint), joint damping (Menagerie 2, ours 0.1; kept, see README)."""
    ours = load_robot("go2")
    menagerie = Path(os.environ["MENAGERIE_ROOT"], "unitree_go2", "scene_mjx.xml")
    legs = {leg.name: leg for leg in ours.legs}
    order = ["FL", "FR", "RL", "RR"]  # Menagerie's body order; the pose flag takes the model's leg order
    pose = ",".join(str(v) for n in order for v in [j.default for j in legs[n].joints])
    got = load_robot(_import(tmp_path, menagerie, "--pose", pose))
    assert [leg.name for leg in got.legs] == order
    assert set(got.joint_names) == set(ours.joint_names)  # same names: the runtime maps them one to one
    for leg in got.legs:
        ref = legs[leg.name]
        np.testing.assert_allclose(leg.origin, ref.origin, atol=1e-4)
        np.testing.assert_allclose(leg.hip_to_thigh, ref.hip_to_thigh, atol=1e-4)
        assert leg.thigh_length == pytest.approx(ref.thigh_length, abs=1e-4)
        assert leg.calf_length == pytest.approx(ref.calf_length, abs=1e-3)
        assert leg.foot_radius == pytest.approx(ref.foot_radius, abs=1e-6)
        assert leg.hip_mass == pytest.approx(ref.hip_mass, abs=1e-3)
        assert leg.thigh_mass == pytest.approx(ref.thigh_mass, abs=1e-3)
        for j, r in zip(leg.joints, ref.joints, strict=True):
            assert j.name == r.name and j.kind == r.kind
            np.testing.assert_array_equal(j.axis, r.axis)
            assert (j.lower, j.upper) == pytest.approx((r.lower, r.upper), abs=1e-4)
            assert (j.action_lower, j.action_upper) == pytest.approx((r.action_lower, r.action_upper), abs=1e-4)
            assert j.default == r.default
            assert j.damping == 2.0 and j.armature == pytest.approx(0.01)  # the file's, not go2.toml's 0.1
    assert got.trunk_mass == pytest.approx(ours.trunk_mass, abs=1e-3)
    np.testing.assert_allclose(got.trunk_inertia, ours.trunk_inertia, rtol=5e-3)
    np.testing.assert_allclose(got.trunk_com, ours.trunk_com, atol=1e-4)
    np.testing.assert_allclose(got.imu_pos, ours.imu_pos, atol=1e-4)
    # measured: 0.293 m on Menagerie's model; go2.toml says 0.31 and its builtin model stands at 0.298
    assert got.base_height == pytest.approx(0.298, abs=0.01)


def test_a_small_mjcf_imports_and_runs_in_the_sim_runtime_with_no_hand_edits(tmp_path, capsys):
    out = _import(tmp_path, MINI)
    err = capsys.readouterr().err
    assert "mesh file(s) not found" in err  # the absent visual mesh: a note, not an error
    desc = load_robot(out)
    assert desc.joint_names[:3] == ("lf_abad", "lf_hip", "lf_knee") and desc.num_legs == 4
    assert desc.legs[0].thigh_length == pytest.approx(0.2) and desc.legs[0].calf_length == pytest.approx(0.2)
    assert desc.total_mass == pytest.approx(13.2)
    assert desc.torque_limit[:3].tolist() == [25.0, 25.0, 35.0]  # the motors' control ranges
    np.testing.assert_allclose(desc.default_pose[:3], [0.1, 0.8, -1.5])  # keyframe 'home'
    assert main(["check", str(out), "--model", str(MINI)]) == 0
    assert "nothing to look at" in capsys.readouterr().out

    from tests.runtime.helpers import lockstep_loop

    hal, loop, probe = lockstep_loop(desc, duration=7.5, model=str(MINI), passive_s=0.5, stand_s=2.0)
    try:
        loop.run()
    finally:
        hal.close()
    assert loop.fault is None
    held = np.array([h for t, mode, h in probe.samples if mode == "STAND" and t >= 2.5])
    assert len(held) >= 240 and np.all(np.abs(held - desc.base_height) <= 0.05 * desc.base_height)

    from unilegs.runtime import cli

    rc = cli.main(["--hal", "sim", "--lockstep", "--duration", "3", "--robot", str(out), "--model", str(MINI)])
    assert rc == cli.EXIT_OK and "PASSIVE->STAND" in capsys.readouterr().out


def test_check_flags_an_action_range_outside_the_default_and_a_robot_that_cannot_stand(tmp_path, capsys):
    text = _import(tmp_path, MINI).read_text()
    weak = tmp_path / "weak.toml"
    weak.write_text(text.replace("kp = 60.0", "kp = 0.5", 1))  # [stand] kp: far too soft to hold 13 kg
    assert main(["check", str(weak)]) == 1
    out = capsys.readouterr().out
    assert "LOOK" in out and "thing(s) to look at" in out


def test_joint_name_patterns():
    assert name_pattern(
        [["FR_hip_joint", "FR_thigh_joint", "FR_calf_joint"], ["FL_hip_joint", "FL_thigh_joint", "FL_calf_joint"]], "x"
    ) == ("{leg}_{joint}_joint", ["FR", "FL"], ["hip", "thigh", "calf"])
    assert name_pattern([["LF_HAA", "LF_HFE", "LF_KFE"], ["RF_HAA", "RF_HFE", "RF_KFE"]], "x")[0] == "{leg}_{joint}"
    from unilegs.robot import DescriptionError

    with pytest.raises(DescriptionError, match="one pattern"):
        name_pattern([["j1", "j2", "j3"], ["j4", "j5", "j6"]], "x")


def _bad(tmp_path: Path) -> dict[str, list[str]]:
    xml = MINI.read_text()
    cases = {
        "missing": [str(tmp_path / "nope.xml")],
        "not mjcf": [str(_write(tmp_path / "junk.xml", "hello"))],
        "not a model file": [str(_write(tmp_path / "robot.stl", "solid"))],
        "no free joint": [
            str(
                _write(
                    tmp_path / "nofree.xml",
                    xml.replace('<freejoint name="root"/>', "").replace('qpos="0 0 0.30 1 0 0 0 ', 'qpos="'),
                )
            )
        ],
        "two-joint leg": [
            str(
                _write(
                    tmp_path / "short.xml",
                    xml.replace('<joint name="lf_knee" class="knee"/>', "")
                    .replace('<motor name="lf_knee_motor" joint="lf_knee" ctrlrange="-35 35"/>', "")
                    .replace(" 0.1 0.8 -1.5 -0.1", " 0.1 0.8 -0.1", 1),
                )
            )
        ],
        "no keyframe": [str(_write(tmp_path / "nokey.xml", xml.split("<keyframe>")[0] + "</mujoco>\n"))],
        "bad pose": [str(MINI), "--pose", "0.1,x,-1.5"],
        "pose count": [str(MINI), "--pose", "0.1,0.8"],
        "pose outside range": [str(MINI), "--pose", "0.1,0.8,0.5"],
        "output exists": [str(MINI), "-o", str(_write(tmp_path / "exists.toml", "x"))],
        "output folder": [str(MINI), "-o", str(tmp_path / "no" / "such" / "r.toml")],
        "output not toml": [str(MINI), "-o", str(tmp_path / "r.json")],
        "nan gain": [str(MINI), "--kp", "nan"],
        "empty name": [str(MINI), "--name", ""],
        "name with a path": [str(MINI), "--name", "sub/dir"],
    }
    return cases


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "case",
    [
        "missing",
        "not mjcf",
        "not a model file",
        "no free joint",
        "two-joint leg",
        "no keyframe",
        "bad pose",
        "pose count",
        "pose outside range",
        "output exists",
        "output folder",
        "output not toml",
        "nan gain",
        "empty name",
        "name with a path",
    ],
)
def test_import_bad_input_is_one_line_exit_2_and_writes_nothing(case, tmp_path, capsys, monkeypatch):
    argv = _bad(tmp_path)[case]
    before = sorted(p.name for p in tmp_path.rglob("*"))
    monkeypatch.chdir(tmp_path)  # the default output (<name>.toml) would land here
    if "-o" not in argv:
        argv = [*argv, "-o", str(tmp_path / "out.toml")]
    assert main(["import", *argv]) == EXIT_USAGE
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.startswith("unilegs-robot:") and "note:" not in x]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


@pytest.mark.parametrize(
    "argv", [["check", "nosuchbot"], ["check", "/no/such.toml"], ["check", "go2", "--model", "/no/such.xml"], ["frob"]]
)
def test_check_bad_input_is_one_line_exit_2(argv, capsys):
    with pytest.raises(SystemExit) if argv == ["frob"] else _nothing() as e:
        rc = main(argv)
    rc = e.value.code if argv == ["frob"] else rc
    assert rc == EXIT_USAGE
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("unilegs-robot"), err


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_the_urdf_twin_imports_to_the_same_robot(tmp_path, capsys):
    """URDF through MuJoCo's own parser (a free joint added to the root link): the MJCF's kinematics and masses;
    the stand differs by the MJCF's armature (URDF has none), within 5 mm."""
    mjcf = load_robot(_import(tmp_path, MINI))
    urdf_out = tmp_path / "urdf.toml"
    assert (
        main(
            [
                "import",
                str(MINI.with_suffix(".urdf")),
                "-o",
                str(urdf_out),
                "--pose",
                "0.1,0.8,-1.5,-0.1,0.8,-1.5,0.1,1.0,-1.5,-0.1,1.0,-1.5",
            ]
        )
        == 0
    )  # the MJCF keyframe
    assert "free joint was added" in capsys.readouterr().err
    urdf = load_robot(urdf_out)
    assert urdf.joint_names == mjcf.joint_names
    for a, b in zip(urdf.legs, mjcf.legs, strict=True):
        for f in ("origin", "hip_to_thigh"):
            np.testing.assert_allclose(getattr(a, f), getattr(b, f), atol=1e-9)
        for f in ("thigh_length", "calf_length", "foot_radius", "hip_mass", "thigh_mass", "calf_mass", "foot_mass"):
            assert getattr(a, f) == pytest.approx(getattr(b, f), abs=1e-9), f
    for a, b in zip(urdf.joints, mjcf.joints, strict=True):
        assert (a.axis, a.lower, a.upper, a.torque_limit, a.default, a.damping, a.frictionloss) == (
            b.axis,
            b.lower,
            b.upper,
            b.torque_limit,
            b.default,
            b.damping,
            b.frictionloss,
        )
        assert a.armature == 0.0 and b.armature == pytest.approx(0.01)
    assert urdf.total_mass == pytest.approx(mjcf.total_mass, abs=1e-9)
    np.testing.assert_allclose(urdf.trunk_inertia, mjcf.trunk_inertia, atol=1e-9)
    assert urdf.base_height == pytest.approx(mjcf.base_height, abs=5e-3)
