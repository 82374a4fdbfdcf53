"""Fault and abuse matrix, part 1: every bad input of issue 12 ("Why") is refused with one line, exit code 2 (3 for a
policy that does not fit, as documented), no traceback, and before any HAL opens or anything is written.

Rows (issue bullet -> test):
* safety checks switched off by a typo (``--max-tilt nan``, ``--rate 0`` ...) -> ``test_bad_numeric_flag_is_refused``
  and ``test_configs_refuse_what_would_switch_a_check_off``;
* a bad ``--can-config`` (missing motor, duplicate id, rate_hz = 0, unknown key, damp_kd = -5, not UTF-8)
  -> ``test_bad_can_config_is_refused``;
* ``--record`` to an unwritable path -> ``test_unwritable_record_path_is_refused_before_the_hal_opens``;
* a robot TOML with a bad ``joint_name_format``, non-UTF-8 bytes, a typo (``dampkd``), absurd sizes
  -> ``test_bad_robot_description_is_refused``;
* an ONNX with float64 / int64 inputs or a rank-1 output -> ``test_malformed_onnx_is_refused``;
* ``unilegs-export -o`` a directory -> ``test_export_to_a_directory_is_refused``;
* a crafted checkpoint pickle -> ``test_crafted_checkpoint_runs_nothing`` (``weights_only=True``).

Found by a review of every command's bad input (session 8), each once a traceback or a lost / replaced file:
``--record`` onto an existing file, ``unilegs-export -o`` onto its input, ``unilegs-train pack`` onto its run,
``unilegs-eval --json`` / ``--out`` checked only after the evaluation, ONNX contract entries of the wrong kind,
zenoh endpoints that are not ``<protocol>/<address>``, counts of 0 or less, ``--cmd`` outside the robot's range,
preset and evaluation files not named in their error.

Entry points run in-process (``main(argv)``) so each row costs milliseconds; one row per entry point also runs as a
real subprocess (``test_entry_points_end_user_errors_without_traceback``) to prove the exit code and stderr.
"""

from __future__ import annotations

import math
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper

from unilegs.hal.go2.messages import GO2_MOTOR_NAMES
from unilegs.runtime import cli
from unilegs.runtime.loop import LoopConfig
from unilegs.runtime.policy import OnnxPolicy, PolicyError
from unilegs.runtime.safety import SafetyConfig

REPO = Path(__file__).resolve().parents[2]
GO2_TOML = REPO / "configs" / "robots" / "go2.toml"


@pytest.fixture
def no_hal(monkeypatch):
    """Fail the test if any backend is constructed or opened (the refusal must come first)."""
    opened = []

    def refuse(*a, **k):
        opened.append(a)
        raise AssertionError("a HAL was created although the input was bad")

    monkeypatch.setattr(cli, "make_hal", refuse)
    return opened


def one_line_error(capsys, prefix: str) -> str:
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith(prefix), err
    return lines[0]


# ---- numbers that would switch a safety check off or hang the loop --------------------------------------------------

BAD_FLAGS = [
    ["--max-tilt", "nan"],
    ["--max-tilt", "500"],
    ["--max-tilt", "-1"],
    ["--stale-ms", "nan"],
    ["--stale-ms", "inf"],
    ["--stale-ms", "5"],  # under one 20 ms period: would fault on every tick
    ["--overrun-ms", "nan"],
    ["--overrun-ms", "0"],
    ["--rate", "0"],
    ["--rate", "-5"],
    ["--rate", "nan"],
    ["--rate", "inf"],
    ["--rate", "1e9"],
    ["--duration", "nan"],
    ["--duration", "-1"],
    ["--duration", "inf"],
    ["--warm-ms", "nan"],
    ["--warm-ms", "-2"],
    ["--warm-ms", "15"],
    ["--port", "0"],
    ["--port", "70000"],
    ["--max-state-age-ms", "nan"],
    ["--max-state-age-ms", "0"],
    ["--rate", "abc"],
    ["--cmd", "nan,0,0"],
    ["--cmd", "1,2"],
]


@pytest.mark.parametrize("flags", BAD_FLAGS, ids=[" ".join(f) for f in BAD_FLAGS])
def test_bad_numeric_flag_is_refused(flags, no_hal, capsys):
    with pytest.raises(SystemExit) as e:  # argparse's own refusals exit; ours return
        raise SystemExit(cli.main(["--hal", "sim", "--no-policy", *flags]))
    assert e.value.code == cli.EXIT_USAGE
    line = one_line_error(capsys, "unilegs-run: ")
    assert flags[0] in line
    assert not no_hal


def test_configs_refuse_what_would_switch_a_check_off():
    nan = math.nan
    for kw in (
        {"max_tilt_deg": nan},
        {"max_tilt_deg": 500.0},
        {"stale_state_s": nan},
        {"overrun_s": nan},
        {"velocity_fraction": nan},
        {"joint_margin": -0.1},
        {"torque_fraction": 0.0},
    ):
        with pytest.raises(ValueError, match=next(iter(kw))):
            SafetyConfig(**kw)
    for kw in (
        {"rate_hz": 0.0},
        {"rate_hz": nan},
        {"rate_hz": -5.0},
        {"duration_s": nan},
        {"warm_s": nan},
        {"stand_s": 0.0},
        {"startup_timeout_s": math.inf},
    ):
        with pytest.raises(ValueError, match=next(iter(kw))):
            LoopConfig(**kw)


# ---- CAN config -----------------------------------------------------------------------------------------------------


def can_toml(motors: dict[str, int], extra: str = "", motor_extra: str = "") -> str:
    lines = ['interface = "virtual"', 'channel = "abuse"', extra, "[motors]"]
    lines += [f"{name} = {{ id = {mid}{motor_extra} }}" for name, mid in motors.items()]
    return "\n".join(lines) + "\n"


ALL = {name: i + 1 for i, name in enumerate(GO2_MOTOR_NAMES)}
BAD_CAN = {
    "missing motor": (can_toml({k: v for k, v in ALL.items() if k != "RL_calf_joint"}), "no motor for"),
    "duplicate id": (can_toml({**ALL, "RL_calf_joint": 1}), "unique"),
    "rate_hz = 0": (can_toml(ALL, "rate_hz = 0"), "rate_hz"),
    "rate_hz = nan": (can_toml(ALL, "rate_hz = nan"), "rate_hz"),
    "unknown key": (can_toml(ALL, "rate_hzz = 200"), "did you mean 'rate_hz'"),
    "damp_kd = -5": (can_toml(ALL, "damp_kd = -5"), "damp_kd"),
    "motor typo": (can_toml(ALL, motor_extra=", directon = -1"), "directon"),
    "bad direction": (can_toml(ALL, motor_extra=", direction = 2"), "direction"),
    "inf range": (can_toml(ALL, "[defaults]\nt_max = inf"), "finite"),
    "not toml": ("motors = [", "cannot read"),
}


@pytest.mark.parametrize("case", list(BAD_CAN), ids=list(BAD_CAN))
def test_bad_can_config_is_refused(case, tmp_path, capsys, monkeypatch):
    text, needle = BAD_CAN[case]
    path = tmp_path / "bus.toml"
    path.write_text(text)
    opened = []
    import unilegs.hal.can.backend as can_backend

    monkeypatch.setattr(can_backend.CanHal, "open", lambda self: opened.append(1))
    rc = cli.main(["--hal", "can", "--can-config", str(path), "--no-policy", "--duration", "1"])
    assert rc == cli.EXIT_USAGE
    line = one_line_error(capsys, "unilegs-run: ")
    assert needle in line, line
    assert not opened


def test_can_config_that_is_not_utf8_is_refused(tmp_path, capsys):
    path = tmp_path / "bus.toml"
    path.write_bytes(b'interface = "virtual\xff"\n')
    assert cli.main(["--hal", "can", "--can-config", str(path), "--no-policy"]) == cli.EXIT_USAGE
    assert "UTF-8" in one_line_error(capsys, "unilegs-run: ")


# ---- recording ------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("where", ["file-in-the-way", "directory", "no-permission", "existing-file"])
def test_unwritable_record_path_is_refused_before_the_hal_opens(where, tmp_path, capsys, monkeypatch):
    from unilegs.hal.sim import SimHal

    opened = []
    monkeypatch.setattr(SimHal, "open", lambda self: opened.append(1))
    if where == "file-in-the-way":
        (tmp_path / "afile").write_text("x")
        target = tmp_path / "afile" / "run.mcap"
    elif where == "directory":
        target = tmp_path
    elif where == "existing-file":  # an earlier recording, or the policy given by mistake: never replaced
        target = tmp_path / "earlier.mcap"
        target.write_bytes(b"keep me")
    else:
        if os.geteuid() == 0:
            pytest.skip("root writes anywhere")
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        target = ro / "run.mcap"
    rc = cli.main(["--hal", "sim", "--no-policy", "--duration", "1", "--record", str(target)])
    assert rc == cli.EXIT_USAGE
    assert "cannot record" in one_line_error(capsys, "unilegs-run: ")
    assert not opened
    if where == "existing-file":
        assert target.read_bytes() == b"keep me"


# ---- robot descriptions ---------------------------------------------------------------------------------------------


def edited(old: str, new: str) -> str:
    text = GO2_TOML.read_text()
    assert old in text
    return text.replace(old, new, 1)


BAD_ROBOT = {
    "typo dampkd": (edited("damp_kd = 3.0", "dampkd = 3.0"), "did you mean 'damp_kd'"),
    "typo in a leg": (edited('name = "FR"', 'name = "FR"\ndefault_pos = [0, 0.8, -1.5]'), "default_pos"),
    "unknown table": (edited("\n[control]\n", "\n[contrl]\nkp = 1.0\n[control]\n"), "contrl"),
    "name format field": (
        edited('joint_name_format = "{leg}_{joint}_joint"', 'joint_name_format = "{leg}_{jiont}"'),
        "joint_name_format",
    ),
    "name format without joint": (
        edited('joint_name_format = "{leg}_{joint}_joint"', 'joint_name_format = "{leg}"'),
        "joint_name_format",
    ),
    "name format broken": (
        edited('joint_name_format = "{leg}_{joint}_joint"', 'joint_name_format = "{leg}_{joint"'),
        "joint_name_format",
    ),
    "1e6 m thigh": (edited("thigh_length = 0.213", "thigh_length = 1e6"), "thigh_length"),
    "1e9 kg trunk": (edited("mass = 6.921", "mass = 1e9"), "trunk.mass"),
}


@pytest.mark.parametrize("case", list(BAD_ROBOT), ids=list(BAD_ROBOT))
def test_bad_robot_description_is_refused(case, tmp_path, no_hal, capsys):
    text, needle = BAD_ROBOT[case]
    path = tmp_path / "robot.toml"
    path.write_text(text)
    assert cli.main(["--hal", "sim", "--robot", str(path), "--no-policy"]) == cli.EXIT_USAGE
    assert needle in one_line_error(capsys, "unilegs-run: ")


def test_robot_description_that_is_not_utf8_is_refused(tmp_path, no_hal, capsys):
    path = tmp_path / "robot.toml"
    path.write_bytes(GO2_TOML.read_bytes().replace(b"Unitree Go2", b"Unitree Go2 \xff\xfe", 1))
    assert cli.main(["--hal", "sim", "--robot", str(path), "--no-policy"]) == cli.EXIT_USAGE
    assert "not UTF-8" in one_line_error(capsys, "unilegs-run: ")


# ---- policies -------------------------------------------------------------------------------------------------------


def policy_with_graph(tmp_path: Path, name: str, in_type: int, out_shape: list[int], cast: bool = False) -> Path:
    """The shipped student's contract metadata on a tiny graph: Slice the first 12 observations as the action."""
    shipped = onnx.load(str(cli.shipped_policy("go2")), load_external_data=False)
    obs_size = int(next(p.value for p in shipped.metadata_props if p.key == "unilegs.obs_size"))
    nodes, src = [], "obs"
    if cast:
        nodes.append(helper.make_node("Cast", ["obs"], ["obs_f"], to=TensorProto.FLOAT))
        src = "obs_f"
    consts = [helper.make_tensor(n, TensorProto.INT64, [1], [v]) for n, v in (("s", 0), ("e", 12), ("ax", 1))]
    nodes.append(helper.make_node("Slice", [src, "s", "e", "ax"], ["sl"]))
    out_type = TensorProto.FLOAT if cast or in_type == TensorProto.FLOAT else in_type
    shape = helper.make_tensor("shape", TensorProto.INT64, [len(out_shape)], out_shape)
    nodes.append(helper.make_node("Reshape", ["sl", "shape"], ["action"]))
    graph = helper.make_graph(
        nodes,
        name,
        [helper.make_tensor_value_info("obs", in_type, [1, obs_size])],
        [helper.make_tensor_value_info("action", out_type, out_shape)],
        [*consts, shape],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    for p in shipped.metadata_props:
        model.metadata_props.add(key=p.key, value=p.value)
    path = tmp_path / f"{name}.onnx"
    onnx.save(model, str(path))
    return path


BAD_ONNX = {
    "float64 input": (TensorProto.DOUBLE, [1, 12], False, "tensor(double)"),
    "int64 input": (TensorProto.INT64, [1, 12], True, "tensor(int64)"),
    "rank-1 output": (TensorProto.FLOAT, [12], False, "shape (12,)"),
}


@pytest.mark.parametrize("case", list(BAD_ONNX), ids=list(BAD_ONNX))
def test_malformed_onnx_is_refused(case, tmp_path, go2, no_hal, capsys):
    in_type, out_shape, cast, needle = BAD_ONNX[case]
    path = policy_with_graph(tmp_path, case.replace(" ", "_"), in_type, out_shape, cast)
    with pytest.raises(PolicyError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        OnnxPolicy.load(path, go2)
    assert cli.main(["--hal", "sim", "--policy", str(path)]) == cli.EXIT_REFUSED
    assert needle in one_line_error(capsys, "unilegs-run: refusing policy")


BAD_METADATA = {  # unilegs.<key> -> a value of the wrong kind (each raised a bare ValueError / AttributeError once)
    "kp": '"abc"',
    "control_hz": '"fast"',
    "obs_scales": "[1, 2]",
    "layout": '"nonsense"',
    "default_pose": "[[1, 2], [3]]",
}


@pytest.mark.parametrize("key", list(BAD_METADATA), ids=list(BAD_METADATA))
def test_policy_with_malformed_metadata_is_refused(key, tmp_path, no_hal, capsys):
    """A file whose contract entries are of the wrong kind is refused like a mismatched one, before any HAL."""
    model = onnx.load(str(cli.shipped_policy("go2")))
    kept = [(p.key, p.value) for p in model.metadata_props if p.key != f"unilegs.{key}"]
    del model.metadata_props[:]
    for k, v in [*kept, (f"unilegs.{key}", BAD_METADATA[key])]:  # the shipped student has no layout entry: add it
        model.metadata_props.add(key=k, value=v)
    path = tmp_path / "edited.onnx"
    onnx.save(model, str(path))
    assert cli.main(["--hal", "sim", "--policy", str(path), "--duration", "1"]) == cli.EXIT_REFUSED
    err = capsys.readouterr().err
    assert key in err and "Traceback" not in err


def test_well_formed_tiny_onnx_loads(tmp_path, go2):
    """The control case: the same construction with a float32 (1, 12) output is accepted."""
    policy = OnnxPolicy.load(policy_with_graph(tmp_path, "ok", TensorProto.FLOAT, [1, 12]), go2)
    assert policy(np.arange(policy.obs_size, dtype=np.float32)).shape == (12,)


# ---- export ---------------------------------------------------------------------------------------------------------


def test_export_to_a_directory_is_refused(tmp_path, capsys):
    from unilegs.export import cli as export_cli

    student = Path(__file__).resolve().parents[2] / "models" / "students" / "mlp_dagger.pt"
    for out in (tmp_path, tmp_path / "afile" / "p.onnx"):
        (tmp_path / "afile").write_text("x")
        assert export_cli.main([str(student), "-o", str(out)]) == 2
        assert "directory" in one_line_error(capsys, "unilegs-export: ")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]  # nothing written


def test_export_never_replaces_its_input(tmp_path, capsys):
    """``-o`` naming the checkpoint itself (or any non-.onnx file) is refused before anything is written."""
    import shutil

    from unilegs.export import cli as export_cli

    student = tmp_path / "student.pt"
    shutil.copy(Path(__file__).resolve().parents[2] / "models" / "students" / "mlp_dagger.pt", student)
    before = student.read_bytes()
    for out, why in ((student, "is the input"), (tmp_path / "policy.pt", "ending in .onnx")):
        assert export_cli.main([str(student), "-o", str(out), "--record-steps", "0"]) == 2
        assert why in one_line_error(capsys, "unilegs-export: ")
    assert student.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["student.pt"]


class _Payload:
    """Unpickling this calls ``os.system``: what a crafted checkpoint would do (here: touch a marker file)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


@pytest.mark.parametrize("teacher", [False, True], ids=["student", "teacher"])
def test_crafted_checkpoint_runs_nothing(teacher, tmp_path, capsys):
    import torch

    from unilegs.export import cli as export_cli

    marker = tmp_path / "pwned"
    ckpt = tmp_path / "model_1.pt"
    torch.save({"format": "unilegs-student", "payload": _Payload(marker)}, ckpt)
    # the control: an unsafe load would run it
    assert pickle.loads(pickle.dumps(_Payload(marker))) == 0 and marker.exists()
    marker.unlink()
    (tmp_path / "config.toml").write_text('robot = "go2"\n')
    argv = [str(ckpt), "-o", str(tmp_path / "x.onnx")] + (["--teacher"] if teacher else [])
    assert export_cli.main(argv) == 2
    line = one_line_error(capsys, "unilegs-export: ")
    assert "checkpoint" in line
    assert not marker.exists(), "the crafted checkpoint ran its code"


# ---- the same refusals through real processes -----------------------------------------------------------------------

ENTRY_POINTS = {
    "unilegs-run": ["-m", "unilegs.runtime.cli", "--hal", "sim", "--no-policy", "--rate", "nan"],
    "unilegs-emulate": ["-m", "unilegs.hal.go2.emulate_cli", "go2", "--fault", "delay=abc@1"],
    "unilegs-export": ["-m", "unilegs.export.cli", "nonexistent.pt"],
}


@pytest.mark.parametrize("name", list(ENTRY_POINTS))
def test_entry_points_end_user_errors_without_traceback(name):
    r = subprocess.run([sys.executable, *ENTRY_POINTS[name]], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, (r.returncode, r.stderr)
    err = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert "Traceback" not in r.stderr and len(err) == 1 and err[0].startswith(f"{name}: "), r.stderr


@pytest.mark.parametrize("content", [None, "{ bad json"], ids=["missing", "malformed"])
def test_bad_zenoh_config_is_refused(content, tmp_path, capsys):
    from unilegs.hal.go2 import emulate_cli

    path = tmp_path / "z.json5"
    if content is not None:
        path.write_text(content)
    assert cli.main(["--hal", "go2", "--no-policy", "--zenoh-config", str(path)]) == cli.EXIT_USAGE
    assert "--zenoh-config" in one_line_error(capsys, "unilegs-run: ")
    assert emulate_cli.main(["go2", "--zenoh-config", str(path), "--duration", "1"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.strip().startswith("unilegs-emulate: --zenoh-config"), err


@pytest.mark.parametrize(
    ("argv", "rc"),
    [
        (["--hal", "go2", "--connect", "garbage"], cli.EXIT_USAGE),
        # the estimator's session opens after the policy checks, where refusals are EXIT_REFUSED
        (["--hal", "sim", "--lin-vel-source", "zenoh", "--connect", "garbage"], cli.EXIT_REFUSED),
    ],
    ids=["go2", "sim-lin-vel"],
)
def test_bad_zenoh_endpoint_is_refused(argv, rc, capsys):
    """zenoh's own refusal of an endpoint (a ZError) becomes one line naming the form it needs."""
    from unilegs.hal.go2 import emulate_cli

    assert cli.main([*argv, "--no-policy", "--duration", "1"]) == rc
    assert "<protocol>/<address>" in one_line_error(capsys, "unilegs-run: ")
    assert emulate_cli.main(["go2", "--listen", "garbage", "--duration", "1"]) == 2
    assert "<protocol>/<address>" in one_line_error(capsys, "unilegs-emulate: ")


@pytest.mark.parametrize("teacher", [False, True], ids=["student", "teacher"])
def test_junk_checkpoint_is_one_line(teacher, tmp_path, capsys):
    from unilegs.export import cli as export_cli

    ckpt = tmp_path / "model_1.pt"
    ckpt.write_bytes(b"not a checkpoint")
    (tmp_path / "config.toml").write_text('robot = "go2"\n')
    assert export_cli.main([str(ckpt)] + (["--teacher"] if teacher else [])) == 2
    line = one_line_error(capsys, "unilegs-export: ")
    assert "refused" not in line and "checkpoint" in line, line


def test_crafted_checkpoint_is_refused_on_resume(tmp_path):
    """``unilegs-train teacher --resume`` hands the newest model_*.pt to rsl_rl's runner.load, which unpickles with
    weights_only=False: the file is loaded as plain data first, so a crafted one is refused before it runs."""
    import torch

    from unilegs.training.presets import load_config, save_config
    from unilegs.training.train import train

    cfg = load_config("cpu")
    cfg["robot"], cfg["seed"], cfg["run_name"] = "go2", 0, "abuse"
    cfg["env"]["num_envs"] = 4
    save_config(cfg, tmp_path / "config.toml")
    marker = tmp_path / "pwned"
    torch.save({"actor_state_dict": {}, "payload": _Payload(marker)}, tmp_path / "model_5.pt")
    with pytest.raises(pickle.UnpicklingError):
        train("go2", resume=True, out=tmp_path, iterations=1)
    assert not marker.exists(), "the crafted checkpoint ran its code"


# ---- unilegs-train pack ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("case", ["out-is-run", "no-config", "corrupt", "missing-run", "out-is-file"])
def test_bad_pack_is_refused_and_the_destination_keeps_its_teacher(case, tmp_path, capsys):
    """Every check runs before pack deletes the destination's model_*.pt: a bad --run or --out changes nothing."""
    from unilegs.training.cli import train_main

    run, out = tmp_path / "run", tmp_path / "packed"
    run.mkdir()
    out.mkdir()
    (out / "model_900.pt").write_bytes(b"the committed teacher")
    (run / "config.toml").write_text('robot = "go2"\n')
    (run / "model_5.pt").write_bytes(b"not a pickle")  # only "corrupt" gets as far as reading it
    if case == "no-config":
        (run / "config.toml").unlink()
    elif case == "missing-run":
        run = tmp_path / "nope"
    if case == "out-is-run":
        out = run
    if case == "out-is-file":
        out = tmp_path / "afile"
        out.write_text("x")
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    assert train_main(["pack", "--run", str(run), "--out", str(out)]) == 2
    assert one_line_error(capsys, "unilegs-train pack: ")
    assert {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()} == before


# ---- unilegs-eval outputs -------------------------------------------------------------------------------------------
GO2_TEACHER = Path(__file__).resolve().parents[2] / "models" / "teachers" / "go2" / "model_799.pt"


@pytest.mark.parametrize("where", ["directory", "file-in-the-way", "the-checkpoint"])
def test_eval_output_path_is_refused_before_any_evaluation(where, tmp_path, capsys, monkeypatch):
    """``unilegs-eval teacher --json`` and ``student --out`` are checked before minutes of evaluation, not after."""
    import shutil

    from unilegs.training import distill_cli, evaluate
    from unilegs.training.cli import eval_main

    ran = []
    monkeypatch.setattr(evaluate, "evaluate_policy", lambda *a, **k: ran.append(1))
    monkeypatch.setattr(distill_cli, "normalized_rewards", lambda *a, **k: ran.append(1))
    ckpt = tmp_path / "model_799.pt"
    shutil.copy(GO2_TEACHER, ckpt)
    (tmp_path / "afile").write_text("x")
    target = {"directory": tmp_path, "file-in-the-way": tmp_path / "afile" / "r", "the-checkpoint": ckpt}[where]
    suffix = "" if where == "directory" else ".json"
    argv = ["teacher", "--robot", "go2", "--checkpoint", str(ckpt), "--json", f"{target}{suffix}"]
    if where == "the-checkpoint":
        argv[-1] = str(ckpt)
    assert eval_main(argv) == 2
    assert one_line_error(capsys, "unilegs-eval: ")
    student = Path(__file__).resolve().parents[2] / "models" / "students" / "mlp_dagger.pt"
    out = tmp_path / "afile" / "table3" if where != "directory" else tmp_path / "sub.md"
    if where == "directory":
        (tmp_path / "sub.md").mkdir()
    assert eval_main(["student", "--students", str(student), "--out", str(out.with_suffix(""))]) == 2
    assert one_line_error(capsys, "unilegs-eval: ")
    assert not ran
    assert ckpt.read_bytes() == GO2_TEACHER.read_bytes()


# ---- unilegs-train counts -------------------------------------------------------------------------------------------
BAD_COUNTS = [
    ["teacher", "--robot", "go2", "--envs", "-1"],
    ["teacher", "--robot", "go2", "--envs", "0"],
    ["teacher", "--robot", "go2", "--iterations", "0"],
    ["student", "--kind", "mlp", "--epochs", "-1"],
    ["student", "--kind", "mlp", "--dagger-envs", "0"],
]
BAD_RATES = [["student", "--kind", "mlp", "--lr", v] for v in ("0", "-0.001", "nan", "inf", "2")]


@pytest.mark.parametrize("argv", BAD_COUNTS, ids=[" ".join(a[-2:]) for a in BAD_COUNTS])
def test_bad_training_count_is_refused_before_anything_is_made(argv, tmp_path, capsys):
    """0 or a negative count once fell back to the preset in silence or crashed in torch after the env was built."""
    from unilegs.training.cli import train_main

    out = tmp_path / "run"
    extra = ["--out", str(out)] + (["--data", str(tmp_path)] if argv[0] == "student" else [])
    assert train_main([*argv, *extra]) == 2
    assert f"{argv[-2]} must be a finite integer" in one_line_error(capsys, "unilegs-train")
    assert not out.exists()


@pytest.mark.parametrize("argv", BAD_RATES, ids=[" ".join(a[-2:]) for a in BAD_RATES])
def test_bad_learning_rate_is_refused_before_anything_is_made(argv, tmp_path, capsys):
    from unilegs.training.cli import train_main

    out = tmp_path / "student.pt"
    assert train_main([*argv, "--data", str(tmp_path), "--out", str(out)]) == 2
    assert "--lr must be a finite number in (0, 1]" in one_line_error(capsys, "unilegs-train")
    assert not out.exists()


def test_command_outside_the_robots_range_is_clipped_with_a_note(go2, capsys):
    """``--cmd 100,0,0`` runs at the range's end (where the loop clips it) and says so, and the exit summary's
    'commanded' is the command the policy got, not 100 m/s next to an achieved 1.2."""
    assert cli._clip_to_ranges((100.0, 0.1, -9.0), go2) == (1.0, 0.1, go2.command_ranges["wz"][0])
    out = capsys.readouterr().out
    assert "--cmd vx 100 is outside go2's range" in out and "--cmd wz -9" in out and "vy" not in out


@pytest.mark.parametrize("case", ["preset", "evals-json", "evals-keys"])
def test_bad_training_file_is_named_in_its_one_line(case, tmp_path, capsys):
    """A broken preset or evaluation file: the one line names the file, not only the parser's complaint."""
    from unilegs.training.cli import train_main

    bad = tmp_path / ("bad.toml" if case == "preset" else "bad.json")
    bad.write_text({"preset": "x = ", "evals-json": "{ not json", "evals-keys": '{"terrain": "flat"}'}[case])
    if case == "preset":
        argv = ["teacher", "--robot", "go2", "--preset", str(bad), "--out", str(tmp_path / "run")]
    else:
        argv = ["plot", "--evals", str(bad), "--out", str(tmp_path / "p.png")]
    assert train_main(argv) == 2
    assert str(bad) in one_line_error(capsys, "unilegs-train")
    assert sorted(p.name for p in tmp_path.iterdir()) == [bad.name]


@pytest.mark.parametrize("what", ["empty", "folder", "missing"])
def test_unreadable_init_is_refused_before_the_run_folder_and_env(what, tmp_path, capsys):
    from unilegs.training.cli import train_main

    init = {"empty": tmp_path / "e.pt", "folder": tmp_path / "d", "missing": tmp_path / "nope.pt"}[what]
    if what == "empty":
        init.write_bytes(b"")
    elif what == "folder":
        init.mkdir()
    out = tmp_path / "run"
    assert train_main(["teacher", "--robot", "go2", "--init", str(init), "--out", str(out)]) == 2
    assert "--init" in one_line_error(capsys, "unilegs-train: ")
    assert not out.exists()


@pytest.mark.parametrize(
    ("init", "extra", "says"),
    [
        ("models/teachers/hexapod/model_799.pt", [], "(its layers 315 -> 256 -> 128 -> 64 -> 18; go2"),  # 18 joints
        ("models/teachers/go2/model_799.pt", ["--set", "actor.hidden_dims=[128, 64]"], "needs 225 -> 128 -> 64 -> 12"),
    ],
)
def test_init_of_another_actor_is_refused_before_the_run_folder_and_env(init, extra, says, tmp_path, capsys):
    from unilegs.training.cli import train_main

    out = tmp_path / "run"
    argv = ["teacher", "--robot", "go2", "--init", str(REPO / init), *extra, "--out", str(out)]
    assert train_main(argv) == 2
    err = one_line_error(capsys, "unilegs-train: ")
    assert "does not fit this actor" in err and says in err
    assert not out.exists()
