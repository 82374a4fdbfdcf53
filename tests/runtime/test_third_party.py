"""Another framework's policy through the same runtime: unitree_rl_gym's pre-trained Go2 policy (TorchScript, 48
inputs, tests/data/unitree_rl_gym_go2, see PROVENANCE there), wrapped by ``unilegs-export --wrap`` under the
legged_gym layout, loaded by ``OnnxPolicy.load`` like our own files and walked by the loop; and every refusal the
layout makes possible, each before a file is written or a HAL is opened.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import onnx
import pytest
import torch

from unilegs.export import cli as export_cli
from unilegs.layout import LayoutError, load_layout
from unilegs.runtime import cli as run_cli
from unilegs.runtime.policy import OnnxPolicy

DATA = Path(__file__).resolve().parents[1] / "data" / "unitree_rl_gym_go2"
MOTION = DATA / "motion.pt"
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))


def test_wrapped_file_carries_the_layout_and_matches_the_torchscript(wrapped, go2):
    model = onnx.load(str(wrapped))
    assert [o.version for o in model.opset_import if o.domain in ("", "ai.onnx")] == [18]  # the export's opset
    meta = {p.key: p.value for p in model.metadata_props}
    assert "unilegs.layout" in meta and '"name": "legged_gym_go2"' in meta["unilegs.layout"]
    policy = OnnxPolicy.load(wrapped, go2)
    assert policy.obs_size == 48 and policy.layout.needs == {"base_lin_vel"}
    module = torch.jit.load(str(MOTION)).eval()
    obs = np.random.default_rng(0).normal(0, 0.5, (20, 48)).astype(np.float32)
    with torch.no_grad():
        want = module(torch.from_numpy(obs)).numpy()
    got = np.stack([policy(o) for o in obs])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-5)


def _cli_error(capsys, rc, code=2):
    err = capsys.readouterr().err.strip()
    assert rc == code, err
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    return err


def test_wrap_refuses_a_layout_of_the_wrong_size(tmp_path, capsys):
    out = tmp_path / "x.onnx"
    rc = export_cli.main(["--wrap", str(MOTION), "--layout", "mjlab_velocity_go2", "--robot", "go2", "-o", str(out)])
    err = _cli_error(capsys, rc)
    assert "does not take the layout's 45 inputs" in err
    assert list(tmp_path.iterdir()) == []  # nothing written, no partial file left


def test_wrap_refuses_an_unknown_joint_name(tmp_path, capsys):
    text = Path(load_layout("legged_gym_go2").path).read_text().replace('"FL_hip_joint"', '"FL_hip_jiont"')
    bad = tmp_path / "typo.toml"
    bad.write_text(text)
    rc = export_cli.main(
        ["--wrap", str(MOTION), "--layout", str(bad), "--robot", "go2", "-o", str(tmp_path / "x.onnx")]
    )
    err = _cli_error(capsys, rc)
    assert "['FL_hip_jiont'] not in robot go2" in err and not (tmp_path / "x.onnx").exists()


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--wrap", "nope.pt", "--layout", "legged_gym_go2"], "not found"),
        (["--wrap", str(MOTION), "--layout", "no_such_layout"], "unknown layout"),
        (["--wrap", str(DATA / "go2.yaml"), "--layout", "legged_gym_go2"], "neither an .onnx file nor"),
        (["--wrap", str(MOTION), "--layout", "legged_gym_go2", "--robot", "hexapod"], "not in robot hexapod"),
    ],
)
def test_wrap_bad_input_is_one_line_and_exit_2(argv, message, tmp_path, capsys):
    rc = export_cli.main([*argv, "-o", str(tmp_path / "x.onnx")])
    assert message in _cli_error(capsys, rc)
    assert not (tmp_path / "x.onnx").exists()


def test_wrap_onnx_input_checks_size_and_names(tmp_path, capsys, go2):
    """An ONNX file (Isaac Lab's exporter names its tensors obs / actions): wrapped when it fits, refused when not."""
    torch.manual_seed(0)
    for width, name in ((48, "obs"), (47, "obs"), (48, "policy_obs")):
        net = torch.nn.Sequential(torch.nn.Linear(width, 32), torch.nn.ELU(), torch.nn.Linear(32, 12)).eval()
        src = tmp_path / f"src_{width}_{name}.onnx"
        torch.onnx.export(
            net, (torch.zeros(1, width),), str(src), dynamo=False, input_names=[name], output_names=["actions"]
        )
        out = tmp_path / f"out_{width}_{name}.onnx"
        rc = export_cli.main(
            ["--wrap", str(src), "--layout", "isaaclab_velocity_go2", "--robot", "go2", "-o", str(out)]
        )
        if (width, name) == (48, "obs"):
            assert rc == 0 and OnnxPolicy.load(out, go2).layout.name == "isaaclab_velocity_go2"
            capsys.readouterr()
        elif width == 47:
            assert "takes 47 inputs, layout isaaclab_velocity_go2 assembles 48" in _cli_error(capsys, rc)
        else:
            assert "declares io.input 'obs'" in _cli_error(capsys, rc)


def test_run_refuses_base_lin_vel_on_the_go2_backend_before_any_hal(wrapped, monkeypatch, capsys):
    opened = []
    monkeypatch.setattr(run_cli, "make_hal", lambda *a: opened.append(True))
    rc = run_cli.main(["--hal", "go2", "--robot", "go2", "--policy", str(wrapped), "--duration", "1"])
    err = _cli_error(capsys, rc, run_cli.EXIT_REFUSED)
    assert "reads base_lin_vel, which --hal go2 does not provide" in err and not opened


def test_run_refuses_a_wrapped_file_on_another_robot(wrapped, capsys):
    rc = run_cli.main(["--hal", "sim", "--robot", "a1", "--policy", str(wrapped), "--lockstep", "--duration", "1"])
    assert "wrapped for robot 'go2', not 'a1'" in _cli_error(capsys, rc, run_cli.EXIT_REFUSED)


def _retagged(wrapped, tmp_path, edit):
    """A copy of the wrapped file whose layout metadata was edited (a file that lies about itself)."""
    import json

    model = onnx.load(str(wrapped))
    meta = {p.key: p.value for p in model.metadata_props}
    layout = json.loads(meta["unilegs.layout"])
    edit(layout, meta)
    meta["unilegs.layout"] = json.dumps(layout)
    del model.metadata_props[:]
    onnx.helper.set_model_props(model, meta)
    out = tmp_path / "retagged.onnx"
    onnx.save(model, str(out))
    return out


def test_run_refuses_a_file_whose_layout_does_not_match_its_input(wrapped, tmp_path, capsys):
    mjlab = json_layout("mjlab_velocity_go2")

    def to_mjlab(layout, meta):
        layout.update(mjlab)
        meta["unilegs.obs_size"] = "45"

    bad = _retagged(wrapped, tmp_path, to_mjlab)
    rc = run_cli.main(["--hal", "sim", "--robot", "go2", "--policy", str(bad), "--lockstep", "--duration", "1"])
    assert "does not end in obs_size 45" in _cli_error(capsys, rc, run_cli.EXIT_REFUSED)


def test_run_refuses_a_file_naming_an_unknown_joint(wrapped, tmp_path, capsys):
    def typo(layout, meta):
        layout["joint_names"][0] = "FL_hip_jiont"

    bad = _retagged(wrapped, tmp_path, typo)
    rc = run_cli.main(["--hal", "sim", "--robot", "go2", "--policy", str(bad), "--lockstep", "--duration", "1"])
    assert "['FL_hip_jiont'] not in robot go2" in _cli_error(capsys, rc, run_cli.EXIT_REFUSED)


def json_layout(name):
    import json

    from unilegs.robot import load_robot

    return json.loads(load_layout(name).resolve(load_robot("go2")).to_json())


def test_loop_faults_when_the_state_lacks_base_lin_vel(wrapped, go2):
    """Defence in depth: a backend that passes the CLI check but sends no velocity damps, never runs blind."""
    from helpers import lockstep_loop

    policy = OnnxPolicy.load(wrapped, go2)
    hal, loop, _ = lockstep_loop(go2, policy, duration=4.5)
    state_of = hal.robot.state

    def without_velocity(*args, **kwargs):
        state = state_of(*args, **kwargs)
        state.base_lin_vel = None
        return state

    hal.robot.state = without_velocity
    loop.run()
    hal.close()
    assert loop.fault is not None and "base_lin_vel" in str(loop.fault)


def test_foreign_go2_policy_walks_forward_through_the_runtime(wrapped, go2):
    """The target of the issue: at a 0.5 m/s command, >= 0.35 m/s along the heading over 10 s of WALK, no fall."""
    from runtime_rollout import VelocityProbe

    from unilegs.hal.sim import SimHal
    from unilegs.runtime.loop import ControlLoop, LoopConfig
    from unilegs.runtime.operator import FixedCommand

    policy = OnnxPolicy.load(wrapped, go2)
    hal = SimHal(go2, realtime=False)
    hal.open()
    probe = VelocityProbe(hal)
    loop = ControlLoop(
        hal,
        go2,
        policy,
        FixedCommand((0.5, 0.0, 0.0)),
        hal.clock,
        LoopConfig(duration_s=13.5),
        recorder=probe,
        log=lambda *_: None,
    )
    loop.run()
    hal.close()
    vx, vy, wz, lowest = probe.walk_means()
    walk_ticks = sum(1 for s in probe.samples if s[0] == "WALK")
    assert loop.fault is None, loop.fault
    assert walk_ticks >= 499  # 10 s at 50 Hz
    assert vx >= 0.35, (vx, vy, wz)
    assert lowest > 0.2  # the trunk never came near the ground (standing height 0.31 m)


def test_layout_error_is_a_contract_error():
    """The CLIs catch ContractError: a layout refusal must be one, so it never escapes as a traceback."""
    from unilegs.contract import ContractError

    assert issubclass(LayoutError, ContractError)


def test_wrapped_file_matches_the_torchscript_on_the_observations_the_runtime_assembles(wrapped, go2):
    """Parity on real inputs: every observation the loop fed the wrapped file during a walk, through the source."""
    from helpers import lockstep_loop

    class Recording:  # the policy as the loop sees it, keeping what it was given and what it answered
        def __init__(self, policy):
            self.policy, self.layout, self.meta, self.seen = policy, policy.layout, policy.meta, []

        def __call__(self, obs):
            action = self.policy(obs)
            self.seen.append((obs.copy(), action.copy()))
            return action

    policy = Recording(OnnxPolicy.load(wrapped, go2))
    hal, loop, _ = lockstep_loop(go2, policy, duration=6.0)
    loop.run()
    hal.close()
    obs = np.stack([o for o, _ in policy.seen]).astype(np.float32)
    assert loop.fault is None and len(obs) >= 120
    with torch.no_grad():
        want = torch.jit.load(str(MOTION)).eval()(torch.from_numpy(obs)).numpy()
    np.testing.assert_allclose(np.stack([a for _, a in policy.seen]), want, rtol=0, atol=1e-5)


def test_unilegs_run_walks_the_wrapped_file(wrapped, capsys):
    """The README's command, in lockstep: the CLI path from file to motors, no fault."""
    rc = run_cli.main(
        [
            "--hal",
            "sim",
            "--robot",
            "go2",
            "--policy",
            str(wrapped),
            "--cmd",
            "0.5,0,0",
            "--lockstep",
            "--duration",
            "6",
        ]
    )
    out = capsys.readouterr().out
    assert rc == run_cli.EXIT_OK, out
    assert "48 obs, layout legged_gym_go2" in out and "STAND->WALK" in out and "faults          none" in out
