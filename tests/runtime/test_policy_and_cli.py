"""Policies are checked against the robot before any motor is enabled; the CLI runs end to end."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from unilegs.contract import ContractError, ObservationLayout
from unilegs.export.onnx_io import export_policy
from unilegs.robot import load_robot
from unilegs.runtime import cli
from unilegs.runtime.policy import OnnxPolicy, PolicyError
from unilegs.training.students import MLPTeacherPolicy


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """A small MLP exported for go2 and one for a1."""
    torch.manual_seed(0)
    out = {}
    for robot in ("go2", "a1"):
        desc = load_robot(robot)
        net = MLPTeacherPolicy(ObservationLayout(desc.num_joints).size, desc.num_joints, (32, 32))
        path = tmp_path_factory.mktemp(robot) / f"{robot}.onnx"
        export_policy(net, desc, path)
        out[robot] = path
    return out


def test_matching_policy_loads_and_runs(exported, go2):
    p = OnnxPolicy.load(exported["go2"], go2)
    a = p(np.zeros(p.obs_size, dtype=np.float32))
    assert a.shape == (12,) and np.all(np.isfinite(a))


def test_policy_for_another_robot_is_refused(exported, go2):
    with pytest.raises(ContractError, match="robot: policy has 'a1'"):
        OnnxPolicy.load(exported["a1"], go2)


def test_corrupt_and_missing_files_are_refused(tmp_path, go2, exported):
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(exported["go2"].read_bytes()[:5000])
    with pytest.raises(PolicyError, match="not a loadable ONNX model"):
        OnnxPolicy.load(bad, go2)
    with pytest.raises(PolicyError, match="not found"):
        OnnxPolicy.load(tmp_path / "nope.onnx", go2)


def test_onnx_without_contract_is_refused(tmp_path, go2):
    net = MLPTeacherPolicy(ObservationLayout(12).size, 12, (8,)).eval()
    path = tmp_path / "plain.onnx"
    torch.onnx.export(net, (torch.zeros(2, ObservationLayout(12).size),), str(path), dynamo=True, external_data=False)
    with pytest.raises(ContractError, match="no UniLegs contract"):
        OnnxPolicy.load(path, go2)


def test_cli_refuses_mismatched_policy_before_opening_the_hal(exported, monkeypatch, capsys):
    opened = []
    monkeypatch.setattr(cli, "make_hal", lambda *a: opened.append(True))
    rc = cli.main(["--hal", "sim", "--robot", "go2", "--policy", str(exported["a1"]), "--duration", "1"])
    assert rc == cli.EXIT_REFUSED and not opened
    assert "refusing policy" in capsys.readouterr().err


def test_cli_stand_only_runs_in_lockstep_and_prints_a_summary(capsys, tmp_path):
    rec = tmp_path / "run.mcap"
    rc = cli.main(
        ["--hal", "sim", "--robot", "go2", "--no-policy", "--lockstep", "--duration", "4", "--record", str(rec)]
    )
    out = capsys.readouterr().out
    assert rc == cli.EXIT_OK
    assert "running the stand controller only" in out
    for field in ("loop compute", "period jitter", "missed deadlines", "PASSIVE->STAND", "faults"):
        assert field in out
    from mcap.reader import make_reader

    with open(rec, "rb") as f:
        reader = make_reader(f)
        topics = [ch.topic for _, ch, _ in reader.iter_messages()]
    assert topics.count("/unilegs/tick") == 200 and "/unilegs/event" in topics


def test_cli_walks_with_a_policy(exported, capsys):
    rc = cli.main(
        ["--hal", "sim", "--lockstep", "--duration", "5", "--policy", str(exported["go2"]), "--max-tilt", "89"]
    )
    out = capsys.readouterr().out
    assert "STAND->WALK" in out, out
    assert rc in (cli.EXIT_OK, cli.EXIT_FAULT)  # a random network may well trip a limit: that must end in DAMP


@pytest.mark.parametrize("argv", [["--robot", "nosuchbot"], ["--cmd", "1,2"], ["--cmd", "a,b,c"]])
def test_cli_bad_input_is_a_clear_usage_error(argv, capsys):
    assert cli.main(["--hal", "sim", "--lockstep", "--duration", "1", *argv]) == cli.EXIT_USAGE
    assert "unilegs-run:" in capsys.readouterr().err
