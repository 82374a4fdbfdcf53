"""Collection + distillation + export + runtime load on tiny data (a smoke run of the whole second stage)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from unilegs.contract import initial_action
from unilegs.export.cli import export_student
from unilegs.robot import load_robot
from unilegs.runtime.policy import OnnxPolicy
from unilegs.training.distill import DISTILL_PRESETS, RobotData, distill, rollout_pairs, save_student, student_act_fn
from unilegs.training.evaluate import eval_config
from unilegs.training.students import CheckpointError, load_student


def hold_teacher(desc):
    """A stand-in teacher: the default pose plus a small, state-dependent correction (learnable, not constant)."""
    a0 = initial_action(desc).astype(np.float32)

    def act(obs):
        return np.clip(a0 + 0.1 * np.tanh(obs[:, -desc.num_joints :] - a0), -1, 1)

    return act


@pytest.fixture(scope="module")
def tiny_data():
    p = DISTILL_PRESETS["tiny"]
    out = []
    for robot in ("a1", "hexapod"):
        desc = load_robot(robot)
        teacher = hold_teacher(desc)
        out.append(rollout_pairs(desc, teacher, teacher, p.pairs, p.collect_envs, seed=0, cfg=eval_config("flat")))
    return out


def test_collection_shapes_and_labels(tiny_data):
    a1, hexa = tiny_data
    assert a1.obs.shape == (256, 5 * (9 + 36)) and a1.actions.shape == (256, 12)
    assert hexa.obs.shape == (256, 5 * (9 + 54)) and hexa.actions.shape == (256, 18)
    assert np.all(np.abs(a1.actions) <= 1) and np.isfinite(a1.obs).all()


def test_dataset_round_trip(tmp_path, tiny_data):
    tiny_data[0].save(tmp_path / "a1.npz")
    back = RobotData.load(tmp_path / "a1.npz")
    assert back.robot == "a1" and np.array_equal(back.obs, tiny_data[0].obs)


@pytest.mark.parametrize("kind", ["transformer", "mlp"])
def test_distillation_lowers_the_loss_and_exports(kind, tiny_data, tmp_path):
    from unilegs.training.students import make_student

    torch.manual_seed(0)
    small = {"transformer": {"d_model": 64, "heads": 4, "layers": 1, "ff": 128}, "mlp": {"hidden": (128, 128)}}[kind]
    res = distill(
        tiny_data, model=make_student(kind, **small), epochs=4, batch_size=64, lr=1e-3, patience=10, log=lambda *_: None
    )
    first, best = res.history[0]["val_mse"], res.best_val
    assert best < first
    ckpt = tmp_path / f"{kind}.pt"
    save_student(res.model, ckpt, ["a1", "hexapod"])
    model, meta = load_student(ckpt)
    assert meta["student"] == kind
    # zero-shot export for Go2 (never seen), then the runtime loads it against the Go2 description
    report = export_student(ckpt, "go2", tmp_path / "go2.onnx")
    assert report.max_abs_err_random <= 1e-5
    # recorded: the observations the exported policy visits when it drives Go2 in the simulator
    assert report.max_abs_err_recorded is not None and report.max_abs_err_recorded <= 1e-5
    policy = OnnxPolicy.load(tmp_path / "go2.onnx", load_robot("go2"))
    obs = np.zeros(policy.obs_size, dtype=np.float32)
    ref = student_act_fn(model, load_robot("go2"))(obs[None])[0]
    np.testing.assert_allclose(policy(obs), ref, atol=1e-5)


def test_go2_never_enters_distillation(tiny_data):
    bad = RobotData("go2", tiny_data[0].obs, tiny_data[0].actions)
    with pytest.raises(ValueError, match="held-out"):
        distill([bad], epochs=1)


def test_export_refuses_wrong_checkpoints(tmp_path):
    torch.save({"actor_state_dict": {}}, tmp_path / "teacher.pt")
    with pytest.raises(CheckpointError, match="teacher checkpoint"):
        load_student(tmp_path / "teacher.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="not a readable"):
        load_student(tmp_path / "junk.pt")
    with pytest.raises(CheckpointError, match="not found"):
        load_student(tmp_path / "missing.pt")


def test_export_cli_reports_errors(tmp_path, capsys):
    from unilegs.export.cli import main

    assert main([str(tmp_path / "missing.pt")]) == 2
    assert "checkpoint not found" in capsys.readouterr().err


def test_export_cli_refuses_a_robot_the_student_cannot_describe(tmp_path, capsys, monkeypatch):
    """An unknown robot name, and a robot with more joints than the student's padding, end in a message, no file."""
    import unilegs.training.students as students
    from unilegs.export.cli import main
    from unilegs.training.students import make_student

    monkeypatch.setattr(students, "MAX_JOINTS", 12)  # a student padded to 12 joints: the hexapod has 18
    ckpt = tmp_path / "mlp.pt"
    save_student(make_student("mlp", hidden=(32,)), ckpt, ["a1"])
    assert main([str(ckpt), "--robot", "nosuch", "-o", str(tmp_path / "x.onnx")]) == 2
    assert "unknown robot 'nosuch'" in capsys.readouterr().err
    assert main([str(ckpt), "--robot", "hexapod", "-o", str(tmp_path / "x.onnx")]) == 2
    assert "has 18 joints; the student describes at most 12" in capsys.readouterr().err
    assert not (tmp_path / "x.onnx").exists()


def test_export_cli_recorded_dataset(tmp_path, tiny_data, capsys):
    """--recorded takes a collected dataset's observations; one of another robot's size or with a NaN is refused and
    nothing is written."""
    from unilegs.export.cli import main
    from unilegs.training.students import make_student

    ckpt = tmp_path / "mlp.pt"
    save_student(make_student("mlp", hidden=(32,)), ckpt, ["a1", "hexapod"])
    a1, hexapod = tiny_data
    a1.save(tmp_path / "a1.npz")
    hexapod.save(tmp_path / "hexapod.npz")
    assert (
        main(
            [str(ckpt), "--robot", "go2", "--recorded", str(tmp_path / "hexapod.npz"), "-o", str(tmp_path / "bad.onnx")]
        )
        == 2
    )
    assert "robot go2 takes (N, 225)" in capsys.readouterr().err and not (tmp_path / "bad.onnx").exists()
    obs = a1.obs.copy()
    obs[3, 7] = np.nan
    RobotData("a1", obs, a1.actions).save(tmp_path / "corrupt.npz")
    assert (
        main(
            [str(ckpt), "--robot", "a1", "--recorded", str(tmp_path / "corrupt.npz"), "-o", str(tmp_path / "bad.onnx")]
        )
        == 2
    )
    assert "non-finite" in capsys.readouterr().err and not (tmp_path / "bad.onnx").exists()
    assert (
        main([str(ckpt), "--robot", "a1", "--recorded", str(tmp_path / "a1.npz"), "-o", str(tmp_path / "a1.onnx")]) == 0
    )
    line = capsys.readouterr().out
    assert "(recorded)" in line and "n/a" not in line


def test_export_refuses_a_graph_that_differs_from_torch(tmp_path):
    """Parity is enforced: a policy whose output is random per call cannot match its ONNX graph; the file it would
    have replaced is kept and no partial file is left."""
    from unilegs.contract import ContractError
    from unilegs.export.onnx_io import export_policy

    class Noisy(torch.nn.Module):
        def forward(self, obs):
            return torch.rand(obs.shape[0], 12) + 0.0 * obs[:, :12]

    good = tmp_path / "policy.onnx"
    good.write_bytes(b"the previous export")
    with pytest.raises(ContractError, match="differs from torch"):
        export_policy(Noisy(), load_robot("a1"), good)
    assert good.read_bytes() == b"the previous export" and [p.name for p in tmp_path.iterdir()] == ["policy.onnx"]


def test_student_cli_on_tiny_data(tmp_path, tiny_data, capsys):
    from unilegs.training.cli import train_main

    for d in tiny_data:
        d.save(tmp_path / f"{d.robot}.npz")
    out = tmp_path / "mlp.pt"
    rc = train_main(["student", "--kind", "mlp", "--data", str(tmp_path), "--preset", "tiny", "--out", str(out)])
    assert rc == 0 and out.is_file()
    _, meta = load_student(out)
    assert meta["train_robots"] == ["a1", "hexapod"] and meta["history"]
    assert meta["hparams"] == {"hidden": [64, 64]}  # the preset's student size, not the paper's
    # --init continues from a checkpoint (history carried on), and refuses a student of the other kind
    more = tmp_path / "mlp_more.pt"
    assert (
        train_main(
            [
                "student",
                "--kind",
                "mlp",
                "--data",
                str(tmp_path),
                "--preset",
                "tiny",
                "--init",
                str(out),
                "--out",
                str(more),
            ]
        )
        == 0
    )
    _, meta2 = load_student(more)
    assert len(meta2["history"]) > len(meta["history"]) and meta2["init"] == str(out)
    capsys.readouterr()
    assert (
        train_main(
            ["student", "--kind", "transformer", "--data", str(tmp_path), "--preset", "tiny", "--init", str(out)]
        )
        == 2
    )
    assert "is a mlp student" in capsys.readouterr().err


def test_student_cli_says_it_trains_the_init_network_not_the_presets(tmp_path, tiny_data, capsys):
    """--init brings its own network: the start line names its size (not the preset's) and what will run."""
    from unilegs.training.cli import train_main
    from unilegs.training.students import make_student

    for d in tiny_data:
        d.save(tmp_path / f"{d.robot}.npz")
    init = tmp_path / "narrow.pt"
    save_student(make_student("mlp", hidden=[32]), init, [d.robot for d in tiny_data])
    argv = ["student", "--kind", "mlp", "--data", str(tmp_path), "--preset", "tiny", "--init", str(init)]
    assert train_main([*argv, "--epochs", "2", "--out", str(tmp_path / "more.pt")]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert "mlp {'hidden': [32]} on ['a1', 'hexapod']" in first and first.endswith("pairs, 2 epochs")
    assert load_student(tmp_path / "more.pt")[1]["hparams"] == {"hidden": [32]}


def test_student_cli_lr_sets_the_optimiser_step(tmp_path, tiny_data):
    """--lr overrides the preset's rate (recorded in the checkpoint): at 1e-9 the weights stay where --init left them,
    at the preset's rate they move."""
    from unilegs.training.cli import train_main
    from unilegs.training.students import make_student

    for d in tiny_data:
        d.save(tmp_path / f"{d.robot}.npz")
    init = tmp_path / "init.pt"
    save_student(make_student("mlp", hidden=[32]), init, [d.robot for d in tiny_data])
    argv = ["student", "--kind", "mlp", "--data", str(tmp_path), "--preset", "tiny", "--init", str(init)]
    moved = {}
    for name, extra in (("slow", ["--lr", "1e-9"]), ("preset", [])):
        assert train_main([*argv, *extra, "--epochs", "1", "--out", str(tmp_path / f"{name}.pt")]) == 0
        model, meta = load_student(tmp_path / f"{name}.pt")
        assert meta["lr"] == (1e-9 if extra else DISTILL_PRESETS["tiny"].lr)
        start = load_student(init)[0].state_dict()
        moved[name] = max(float((t - start[k]).abs().max()) for k, t in model.state_dict().items())
    assert moved["slow"] < 1e-6 < 1e-3 < moved["preset"]


def test_student_cli_without_data_is_a_clear_error(tmp_path, capsys):
    from unilegs.training.cli import train_main

    assert train_main(["student", "--kind", "mlp", "--data", str(tmp_path)]) == 2
    assert "no datasets" in capsys.readouterr().err


def test_table_and_bar_plot(tmp_path):
    from unilegs.training.distill import format_table
    from unilegs.training.distill_cli import bar_plot

    table = {
        r: {"transformer": v, "mlp": v - 0.05}
        for r, v in (
            ("a1", 0.8),
            ("aliengo", 0.97),
            ("anymal", 0.96),
            ("hexapod", 0.99),
            ("octopod", 0.98),
            ("go2", 0.72),
        )
    }
    md = format_table(table, ["transformer", "mlp"])
    # a table without episode returns (written before them): values only, and the difference column
    assert "| *Average (training)* | 1.0000 | 0.9400 | 0.8900 | 0.0500 |" in md
    assert md.strip().endswith("| 0.7200 | 0.6700 | 0.0500 |")
    bar_plot(table, ["transformer", "mlp"], tmp_path / "t.png")
    assert (tmp_path / "t.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_student_cli_dagger_rounds_aggregate_teacher_labels(tmp_path, tiny_data, capsys, monkeypatch):
    """DAgger with the committed teachers: each round adds dagger_pairs per robot, labelled by that robot's teacher,
    rolled out in --dagger-envs envs, and retrains --dagger-epochs epochs (the tiny preset's defaults: 8 and 2)."""
    import unilegs.training.distill as distill_module
    from unilegs.training.cli import train_main

    envs_used, damping_used = [], []

    def recording_rollout(*args, **kwargs):
        envs_used.append(args[4])  # rollout_pairs(desc, driver, labeller, pairs, num_envs, seed, env config, ...)
        damping_used.append(args[6]["randomization"]["joint_damping"]["range"])
        return rollout_pairs(*args, **kwargs)

    monkeypatch.setattr(distill_module, "rollout_pairs", recording_rollout)

    teachers = Path(__file__).resolve().parents[2] / "models" / "teachers"
    for d in tiny_data:
        d.save(tmp_path / f"{d.robot}.npz")
    out, dag = tmp_path / "mlp.pt", tmp_path / "mlp_dagger.pt"
    assert train_main(["student", "--kind", "mlp", "--data", str(tmp_path), "--preset", "tiny", "--out", str(out)]) == 0
    capsys.readouterr()
    assert (
        train_main(
            [
                "student",
                "--kind",
                "mlp",
                "--data",
                str(tmp_path),
                "--preset",
                "tiny",
                "--init",
                str(out),
                "--dagger",
                "--dagger-rounds",
                "2",
                "--dagger-epochs",
                "3",
                "--dagger-envs",
                "4",
                "--teachers",
                str(teachers),
                "--dagger-set",
                "randomization.joint_damping.range=[1.5, 2.0]",
                "--out",
                str(dag),
            ]
        )
        == 0
    )
    log = capsys.readouterr().out
    assert log.splitlines()[0].endswith("pairs, DAgger only, from --init")
    per_round = DISTILL_PRESETS["tiny"].dagger_pairs * len(tiny_data)
    start = sum(len(d.obs) for d in tiny_data)
    assert f"dagger round 1: {start + per_round} pairs" in log
    assert f"dagger round 2: {start + 2 * per_round} pairs" in log
    # patience 2 cannot stop before the third epoch is logged, so each round prints epochs 0, 1, 2 and no more
    assert log.count("epoch   2 ") == 2 and "epoch   3 " not in log
    assert envs_used == [4] * (2 * len(tiny_data))
    assert damping_used == [[1.5, 2.0]] * (2 * len(tiny_data))  # --dagger-set over every teacher's own config
    _, meta = load_student(dag)
    assert meta["dagger"] is True and meta["init"] == str(out)
    # the checkpoint keeps each round's epochs after --init's, and its best_val_mse is the saved model's own
    _, init_meta = load_student(out)
    rounds = [h.get("dagger_round") for h in meta["history"]]
    assert rounds == [None] * len(init_meta["history"]) + [1] * 3 + [2] * 3
    last = min(h["val_mse"] for h in meta["history"] if h.get("dagger_round") == 2)
    assert meta["best_val_mse"] == last != init_meta["best_val_mse"]
    assert f"best val mse {last:.5f}, DAgger round 2" in log
    assert meta["dagger_env_overrides"] == {"randomization": {"joint_damping": {"range": [1.5, 2.0]}}}
    bad = ["student", "--kind", "mlp", "--data", str(tmp_path), "--dagger", "--out", str(tmp_path / "x.pt")]
    assert train_main([*bad, "--dagger-set", "randomization.joint_dampign.range=[1, 2]"]) == 2
    err = capsys.readouterr().err
    assert "joint_dampign" in err and len(err.strip().splitlines()) == 1 and not (tmp_path / "x.pt").exists()


def test_collect_and_student_refuse_devices_this_install_cannot_run(tmp_path, capsys, tiny_data):
    import torch

    from unilegs.training.cli import train_main

    out = tmp_path / "pairs"
    assert train_main(["collect", "--engine", "batch", "--device", "cuda", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--engine batch runs MuJoCo on CPU threads" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()  # refused before anything is written
    if not torch.cuda.is_available():
        for d in tiny_data:
            d.save(tmp_path / f"{d.robot}.npz")
        student = tmp_path / "s.pt"
        argv = ["student", "--kind", "mlp", "--data", str(tmp_path), "--preset", "tiny", "--device", "cuda"]
        assert train_main(argv + ["--out", str(student)]) == 2
        assert "sees no CUDA device" in capsys.readouterr().err
        assert not student.exists()


def test_collect_and_student_refuse_a_teacher_of_no_training_robot(tmp_path, capsys, tiny_data):
    from unilegs.training.cli import train_main

    out = tmp_path / "pairs"
    for item, says in (("go2=models/teachers/go2/model_799.pt", "'go2' is not a training robot"), ("a1", "robot=")):
        assert train_main(["collect", "--teacher", item, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert says in err and len(err.strip().splitlines()) == 1 and not out.exists()
    for d in tiny_data:
        d.save(tmp_path / f"{d.robot}.npz")
    student = tmp_path / "s.pt"
    argv = ["student", "--kind", "mlp", "--data", str(tmp_path), "--preset", "tiny", "--dagger", "--out", str(student)]
    assert train_main([*argv, "--teacher", "go2=models/teachers/go2/model_799.pt"]) == 2  # before any training
    assert "'go2' is not a training robot" in capsys.readouterr().err and not student.exists()


def test_collect_and_student_refuse_bad_teachers_and_data_before_any_work(tmp_path, capsys, tiny_data, monkeypatch):
    """A missing or foreign teacher checkpoint and a foreign pairs file: one line, exit 2, before any rollout or
    training, nothing written."""
    import unilegs.training.distill as distill_module
    from unilegs.training import distill_cli
    from unilegs.training.cli import train_main

    ran = []
    monkeypatch.setattr(distill_module, "collect", lambda *a, **k: ran.append("collect"))
    monkeypatch.setattr(distill_cli, "distill", lambda *a, **k: ran.append("distill"))
    student_pt = Path(__file__).resolve().parents[2] / "models" / "students" / "mlp.pt"
    (tmp_path / "t").mkdir()
    (tmp_path / "t" / "model_1.pt").write_bytes(student_pt.read_bytes())  # a student where a teacher belongs
    out = tmp_path / "pairs"
    bad = {"missing": str(tmp_path / "nope.pt"), "student": str(tmp_path / "t" / "model_1.pt")}
    for path in bad.values():
        assert train_main(["collect", "--teacher", f"a1={path}", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1 and not out.exists(), err
    data = tmp_path / "data"
    data.mkdir()
    for d in tiny_data:
        d.save(data / f"{d.robot}.npz")
    student = tmp_path / "s.pt"
    argv = ["student", "--kind", "mlp", "--data", str(data), "--preset", "tiny", "--out", str(student)]
    assert train_main([*argv, "--dagger", "--teacher", f"a1={bad['missing']}"]) == 2
    assert "not found" in capsys.readouterr().err
    (data / "a1.npz").write_text("junk")
    assert train_main(argv) == 2
    err = capsys.readouterr().err
    assert "a1.npz: not a pairs file" in err and len(err.strip().splitlines()) == 1
    assert not ran and not student.exists()


def test_distill_on_an_explicit_device_returns_a_cpu_model(tiny_data):
    from unilegs.training.distill import distill

    res = distill(
        tiny_data, kind="mlp", epochs=1, batch_size=64, hparams={"hidden": [32]}, device="cpu", log=lambda _: 0
    )
    assert all(p.device.type == "cpu" for p in res.model.parameters())


def test_with_engine_switches_only_the_simulator():
    from unilegs.training.distill import with_engine
    from unilegs.training.presets import load_config

    cfg = load_config("cpu")
    warp = with_engine(cfg, "warp", "cuda")
    assert warp["env"]["engine"] == "warp" and warp["env"]["device"] == "cuda"
    assert cfg["env"]["engine"] == "batch"  # the teacher's config is not modified
    assert {k: v for k, v in warp["env"].items() if k not in ("engine", "device")} == {
        k: v for k, v in cfg["env"].items() if k not in ("engine", "device")
    }
    assert with_engine(cfg, None, None) is cfg
