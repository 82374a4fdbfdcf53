"""The engine switch without the warp extra: the default engine is ``mujoco.batch`` itself, importing UniLegs never
imports Warp, a choice this installation cannot run is one line and exit code 2 before anything is built, and
torch's OpenMP threads spin only briefly after an op, then sleep, so they leave the cores to MuJoCo's threads."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys

import mujoco.batch
import pytest
import torch

from unilegs.robot import load_robot
from unilegs.training import sim
from unilegs.training.cli import train_main
from unilegs.training.env import LocomotionEnv
from unilegs.training.presets import load_config


def test_default_engine_is_mujoco_batch():
    cfg = load_config("cpu", {"env": {"num_envs": 4, "nthread": 1}, "terrain": {"kind": "flat"}})
    assert (cfg["env"]["engine"], cfg["env"]["device"]) == ("batch", "cpu")
    env = LocomotionEnv(load_robot("go2"), cfg)
    assert type(env.batch) is mujoco.batch.Batch
    del cfg["env"]["engine"], cfg["env"]["device"]  # a run config written before the switch
    assert type(sim.make_simulator(env.model, 2, cfg["env"])) is mujoco.batch.Batch


def test_importing_the_project_never_imports_warp():
    code = (
        "import sys, unilegs.training.env, unilegs.training.train, unilegs.training.cli, unilegs.training.sim; "
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('warp', 'mujoco_warp')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def _openmp_settings(**chosen: str) -> str:
    """What torch's OpenMP (libgomp) read when torch loaded after a training command's module, as it prints it."""
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")}
    run = subprocess.run(
        [sys.executable, "-c", "import unilegs.training.cli, torch; torch.ones(2).sum()"],
        capture_output=True,
        text=True,
        check=True,
        env=env | chosen | {"OMP_DISPLAY_ENV": "VERBOSE"},
    )
    return run.stderr


def test_torch_loads_with_openmp_workers_that_spin_briefly_then_sleep_unless_the_user_chose():
    from unilegs.training import OPENMP_SPINCOUNT

    default = _openmp_settings()
    if "GOMP_SPINCOUNT" not in default:  # a torch build on another OpenMP runtime than GNU libgomp
        pytest.skip("torch's OpenMP is not libgomp: its settings report differs")
    # a short spin: libgomp's own default is 300000 rounds, PASSIVE alone 0
    assert f"GOMP_SPINCOUNT = '{OPENMP_SPINCOUNT}'" in default
    active = _openmp_settings(OMP_WAIT_POLICY="ACTIVE")  # the user's policy, with libgomp's own spin for it
    assert "OMP_WAIT_POLICY = 'ACTIVE'" in active and "GOMP_SPINCOUNT = '30000000000'" in active
    spin = _openmp_settings(GOMP_SPINCOUNT="123")  # the user's spin count wins
    assert "GOMP_SPINCOUNT = '123'" in spin


def _refusal(capsys, argv: list[str], tmp_path) -> str:
    rc = train_main(["teacher", "--robot", "go2", "--iterations", "1", "--out", str(tmp_path / "run"), *argv])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert not (tmp_path / "run").exists(), "refused before anything was written"
    return err


def test_engine_warp_without_the_extra_is_one_line_with_the_install_command(monkeypatch, capsys, tmp_path):
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name in ("mujoco_warp", "warp") else real(name, *a)
    )
    err = _refusal(capsys, ["--engine", "warp"], tmp_path)
    assert "pip install -e '.[warp]'" in err


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has CUDA: nothing to refuse")
def test_device_cuda_without_cuda_is_one_line(capsys, tmp_path):
    if importlib.util.find_spec("mujoco_warp") is None:
        pytest.skip("without the warp extra --engine warp is refused first (tested above)")
    assert "no CUDA device" in _refusal(capsys, ["--engine", "warp", "--device", "cuda"], tmp_path)


def test_engine_batch_on_cuda_is_refused(capsys, tmp_path):
    assert "--engine warp for a GPU" in _refusal(capsys, ["--device", "cuda"], tmp_path)


def test_bad_values_from_a_config_are_one_line():
    with pytest.raises(sim.EngineError, match="engine must be one of batch, warp, got 'physx'"):
        sim.check_engine("physx", "cpu")
    with pytest.raises(sim.EngineError, match="device must be one of cpu, cuda, got 'tpu'"):
        sim.check_engine("batch", "tpu")


def test_device_under_torchrun_is_the_local_rank(monkeypatch):
    monkeypatch.setenv("LOCAL_RANK", "3")
    assert sim.resolve_device("cuda") == "cuda:3" and sim.resolve_device("cpu") == "cpu"
