"""Configs and models, a 2-iteration PPO run that writes checkpoints, resume, evaluation on a tiny budget, plotting."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from unilegs.robot import load_robot
from unilegs.training.cli import eval_main, train_main
from unilegs.training.evaluate import evaluate_policy, load_teacher
from unilegs.training.models import LayerNormMLPModel
from unilegs.training.presets import load_config, to_toml
from unilegs.training.stance import standing_action, standing_height


def test_presets_resolve_and_round_trip():
    cpu, paper = load_config("cpu"), load_config("paper")
    assert cpu["env"]["num_envs"] == 256 and cpu["actor"]["hidden_dims"] == [256, 128, 64]
    assert cpu["actor"]["distribution_cfg"]["init_std"] == 0.25 and cpu["algorithm"]["entropy_coef"] == 0.005
    assert paper["actor"]["hidden_dims"] == [1024, 768, 512, 256, 128] == paper["critic"]["hidden_dims"]
    assert paper["actor"]["class_name"] == "unilegs.training.models:LayerNormMLPModel"
    assert paper["env"]["num_envs"] == 4096 and paper["randomization"]["obs_noise"]["enabled"]
    assert cpu["runner"]["obs_groups"] == {"actor": ["policy"], "critic": ["critic"]}
    for cfg in (cpu, paper):
        assert tomllib.loads(to_toml(cfg)) == cfg
    with pytest.raises(ValueError, match="unknown training preset"):
        load_config("gpu-cluster")


def test_a_run_of_an_older_schema_rolls_out_in_its_own_terrain_and_randomisation(capsys):
    """The committed flat Aliengo teacher's config predates renamed keys and the sim-to-real items: collection and
    DAgger roll it out on its own flat ground with its own randomisation, the items it never had off."""
    from unilegs.training.presets import env_config_of, read_config

    run = read_config(Path(__file__).parents[2] / "models/teachers/aliengo/config.toml")
    assert "max_target_step" in run["env"] and "joint_damping" not in run["randomization"]
    cfg = env_config_of(run)
    assert "rolling out in the current cpu preset" in capsys.readouterr().err
    assert load_config("cpu")["terrain"]["kind"] == "mixed" and cfg["terrain"]["kind"] == "flat"
    assert cfg["robot"] == "aliengo" and "max_target_step" not in cfg["env"]
    rnd = cfg["randomization"]
    assert rnd["ground_friction"]["enabled"] and rnd["ground_friction"]["range"] == [0.4, 1.25]
    assert not any(rnd[k]["enabled"] for k in ("joint_damping", "armature", "action_latency", "obs_noise"))
    assert not cfg["family"]["enabled"] and cfg["env"]["critic_frames"] == 0


def test_a_run_that_predates_a_key_rolls_out_at_todays_default_with_a_note(capsys):
    """go2-robust's config fits today's schema but predates the curriculum's keys and [family]: it rolled out with a
    KeyError; now those keys take today's defaults, [family] is off as it was, the run's own values stay, and a note
    names what was filled."""
    from unilegs.training.env import LocomotionEnv
    from unilegs.training.presets import env_config_of, read_config, validate

    run = read_config(Path(__file__).parents[2] / "models/teachers/go2-robust/config.toml")
    validate(run, load_config("cpu"))  # no unknown key: the older-schema path alone would not catch it
    assert "curriculum_up" not in run["terrain"] and "family" not in run
    cfg = env_config_of(run)
    err = capsys.readouterr().err
    assert "predates env.critic_frames, terrain.curriculum_up" in err and "family" in err
    assert cfg["terrain"]["curriculum_up"] == load_config("cpu")["terrain"]["curriculum_up"]
    assert not cfg["family"]["enabled"]
    assert cfg["env"]["critic_frames"] == 0  # all frames, as a run before the key trained (today's default: 1)
    assert cfg["terrain"]["kind"] == run["terrain"]["kind"] == "mixed"
    for key, item in run["randomization"].items():  # the run's own randomisation is kept as it was
        assert (
            cfg["randomization"][key] == item
            if not isinstance(item, dict)
            else item.items() <= cfg["randomization"][key].items()
        ), key
    env = LocomotionEnv(load_robot("go2"), cfg, num_envs=2, seed=0)
    env.step(torch.zeros(2, env.num_actions))


def test_a_run_with_every_key_is_rolled_out_as_it_is(capsys):
    from unilegs.training.presets import env_config_of

    run = load_config("cpu") | {"robot": "go2"}
    assert env_config_of(run) is run and capsys.readouterr().err == ""


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # torch 2.13 deprecates torch.jit.script; rsl_rl uses it
def test_layernorm_model_has_a_layernorm_after_each_hidden_layer():
    obs = TensorDict({"policy": torch.zeros(3, 20)}, batch_size=[3])
    m = LayerNormMLPModel(
        obs,
        {"actor": ["policy"]},
        "actor",
        4,
        hidden_dims=[32, 16],
        obs_normalization=True,
        distribution_cfg={"class_name": "GaussianDistribution", "init_std": 0.5},
    )
    kinds = [type(x).__name__ for x in m.mlp]
    assert kinds == ["Linear", "LayerNorm", "ELU", "Linear", "LayerNorm", "ELU", "Linear"]
    assert m(obs).shape == (3, 4)
    torch.jit.script(m.as_jit())  # rsl_rl's export path still works


def test_standing_action_holds_the_trunk_up():
    desc = load_robot("go2")
    a = standing_action(desc)
    assert np.all(np.abs(a) <= 1.0)
    assert standing_height(desc, a) > 0.9 * desc.base_height


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    rc = train_main(["teacher", "--robot", "go2", "--iterations", "2", "--out", str(out), "--envs", "16"])
    assert rc == 0
    return out


def test_ppo_smoke_writes_checkpoints_and_config(run_dir):
    names = sorted(p.name for p in run_dir.iterdir())
    assert "config.toml" in names and "model_0.pt" in names and "model_1.pt" in names
    assert any(n.startswith("events.out.tfevents") for n in names)
    cfg = tomllib.loads((run_dir / "config.toml").read_text())
    assert cfg["robot"] == "go2" and cfg["env"]["num_envs"] == 16 and cfg["preset"] == "cpu"
    ck = torch.load(run_dir / "model_1.pt", weights_only=True)
    assert ck["iter"] == 1 and "actor_state_dict" in ck and "critic_state_dict" in ck


def test_a_new_run_into_a_used_directory_is_refused(run_dir, capsys):
    before = sorted(p.name for p in run_dir.iterdir())
    assert train_main(["teacher", "--robot", "go2", "--iterations", "1", "--out", str(run_dir), "--envs", "16"]) == 2
    assert "already holds checkpoints" in capsys.readouterr().err
    assert sorted(p.name for p in run_dir.iterdir()) == before  # nothing written, nothing lost


def test_resume_continues_from_the_newest_checkpoint(run_dir):
    assert train_main(["teacher", "--robot", "go2", "--iterations", "1", "--out", str(run_dir), "--resume"]) == 0
    assert (run_dir / "model_2.pt").is_file()


def test_eval_on_a_tiny_budget(run_dir, capsys):
    desc, act, _ = load_teacher(run_dir / "model_1.pt")
    cmds = ((0.5, 0.0, 0.0), (0.0, 0.0, 0.0))
    res = evaluate_policy(desc, act, episodes=1, commands=cmds)
    again = evaluate_policy(desc, act, episodes=1, commands=cmds)
    assert res["return"] == again["return"]  # fixed seeds, deterministic policy
    assert res["episodes"] == 2 and 0.0 <= res["tracking"] <= 1.0 and 0.0 <= res["fall_rate"] <= 1.0
    assert [c["command"] for c in res["per_command"]] == [list(c) for c in cmds]
    # a policy that stands still tracks the zero command well and the 0.5 m/s one badly
    stand = standing_action(desc)
    res = evaluate_policy(desc, lambda o: np.tile(stand, (len(o), 1)), episodes=1, commands=cmds)
    zero, walk = res["per_command"][1], res["per_command"][0]
    assert zero["tracking"] > 0.95 and walk["tracking"] < 0.5 and zero["fall"] == 0.0
    assert 0.4 < walk["lin_vel_error"] < 0.6


def test_eval_says_on_which_tile_each_fall_happened():
    desc = load_robot("go2")
    lopsided = np.where(np.arange(desc.num_joints) // 3 % 2, 1.0, -1.0).astype(np.float32)  # left legs out: it rolls

    def limp(obs):
        return np.tile(lopsided, (len(obs), 1))

    cmds = tuple((0.5, 0.0, 0.0) for _ in range(5))
    res = evaluate_policy(desc, limp, terrain="mixed", episodes=2, commands=cmds)
    falls = res["falls_by_terrain"]
    assert res["fall_rate"] > 0.5 and sum(falls.values()) == round(res["fall_rate"] * res["episodes"])
    grid_types = set(load_config("cpu")["terrain"]["proportions"])
    assert set(falls) <= grid_types | {"border"} and len(falls) >= 3  # 10 envs over the grid's columns
    assert evaluate_policy(desc, limp, episodes=1, commands=cmds[:1])["falls_by_terrain"] == {"flat": 1}


def test_eval_cli(run_dir, capsys, monkeypatch):
    import unilegs.training.evaluate as ev

    monkeypatch.setattr(ev, "DEFAULT_COMMANDS", ((0.5, 0.0, 0.0),))  # one 20 s episode keeps the test short
    assert eval_main(["teacher", "--robot", "go2", "--checkpoint", str(run_dir / "model_1.pt"), "--episodes", "1"]) == 0
    out = capsys.readouterr().out
    for key in ("mean episode return", "lin-vel error", "yaw-rate error", "lin-vel tracking", "fall rate"):
        assert key in out
    for robot in ("a1", "hexapod"):  # another robot's teacher: same actor shape (a1) or not (hexapod)
        assert eval_main(["teacher", "--robot", robot, "--checkpoint", str(run_dir / "model_1.pt")]) == 2
        assert "was trained for 'go2'" in capsys.readouterr().err
    assert eval_main(["teacher", "--robot", "go2", "--checkpoint", str(run_dir / "model_99.pt")]) == 2
    assert "teacher checkpoint not found" in capsys.readouterr().err


def test_eval_on_the_held_out_variants_of_the_teachers_family(tmp_path, capsys, monkeypatch):
    import shutil

    import unilegs.training.evaluate as ev

    monkeypatch.setattr(ev, "DEFAULT_COMMANDS", ((0.5, 0.0, 0.0),))
    real = ev.eval_config
    monkeypatch.setattr(
        ev, "eval_config", lambda *a, **k: {**real(*a, **k), "env": {**real(*a, **k)["env"], "episode_length_s": 0.3}}
    )
    a1 = Path("models/teachers/a1/model_799.pt")
    shutil.copy(a1, tmp_path / a1.name)
    config = (a1.parent / "config.toml").read_text()
    (tmp_path / "config.toml").write_text(config + "\n[family]\nenabled = true\ncount = 2\nheld_out_count = 2\n")
    out = tmp_path / "held.json"
    argv = ["teacher", "--robot", "a1", "--checkpoint", str(tmp_path / a1.name), "--held-out", "--episodes", "2"]
    argv += ["--json", str(out)]
    assert eval_main(argv) == 0, capsys.readouterr().err
    printed = capsys.readouterr().out
    assert (
        "a1#held_out0: tracking" in printed and "a1#held_out1: tracking" in printed and "2 held-out variants" in printed
    )
    res = json.loads(out.read_text())
    assert res["variant_names"] == ["a1#held_out0", "a1#held_out1"] and res["episodes"] == 4  # 1 command x 2 x 2
    assert res["tracking"] == pytest.approx(np.mean([v["tracking"] for v in res["variants"]]))
    # the committed teacher trained on no family; --held-out with --model is refused too
    for extra, says in (
        (["--checkpoint", str(a1)], "did not train on a morphology family"),
        (["--checkpoint", str(tmp_path / a1.name), "--model", "menagerie"], "drop --model"),
    ):
        assert eval_main(["teacher", "--robot", "a1", "--held-out", *extra]) == 2
        err = capsys.readouterr().err
        assert says in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("content", [b"\x80\x02junk", b"hello", b"PK\x03\x04 truncated"])  # struct, Key, Runtime
def test_eval_refuses_a_junk_checkpoint_in_one_line(tmp_path, capsys, content):
    junk = tmp_path / "model_5.pt"
    junk.write_bytes(content)
    assert eval_main(["teacher", "--robot", "go2", "--checkpoint", str(junk)]) == 2
    err = capsys.readouterr().err
    assert "not a readable teacher checkpoint" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_plot_evaluations_per_terrain(tmp_path, capsys):
    import json

    from unilegs.training.plot import evaluation_label

    files = []
    for name, res in (
        ("flat", {"terrain": "flat", "tracking": 0.9, "fall_rate": 0.0}),
        (
            "mixed",
            {
                "terrain": "mixed",
                "difficulty": "hard",
                "latency_ms": 20.0,
                "dynamics": "menagerie-like",
                "tracking": 0.6,
                "fall_rate": 0.25,
            },
        ),
    ):
        (tmp_path / name).mkdir()
        files.append(tmp_path / name / "eval.json")
        files[-1].write_text(json.dumps(res))
    assert evaluation_label(json.loads(files[1].read_text()), "t") == "t: mixed/hard +20ms menagerie-like"
    out = tmp_path / "evals.png"
    assert train_main(["plot", "--evals", *map(str, files), "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert train_main(["plot", "--evals", str(tmp_path / "missing.json"), "--out", str(out)]) == 2
    assert "missing.json" in capsys.readouterr().err


def test_plot(run_dir, tmp_path):
    out = tmp_path / "curves.png"
    # metrics/* are logged every iteration; Train/mean_reward (the default) only once an episode has ended, which a
    # 3-iteration run of a standing policy may never see
    assert (
        train_main(
            ["plot", "--runs", str(run_dir), "--out", str(out), "--smooth", "1", "--tag", "metrics/tracking_ratio"]
        )
        == 0
    )
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 1000
    assert (tmp_path / "curves.csv").read_text().startswith("run,iteration,value\ngo2,")


def test_pack_keeps_a_small_loadable_teacher(run_dir, tmp_path):
    """unilegs-train pack: actor + config only, still loadable by load_teacher with the same actions."""
    from unilegs.training.train import latest_checkpoint

    assert train_main(["pack", "--run", str(run_dir), "--out", str(tmp_path / "go2")]) == 0
    packed = latest_checkpoint(tmp_path / "go2")
    full = latest_checkpoint(run_dir)
    assert packed.name == full.name and packed.stat().st_size < full.stat().st_size
    _, act_full, _ = load_teacher(full)
    _, act_packed, _ = load_teacher(packed)
    obs = np.random.default_rng(0).normal(size=(4, 225)).astype(np.float32)
    np.testing.assert_array_equal(act_full(obs), act_packed(obs))


def test_teacher_exports_to_onnx_and_the_runtime_loads_it(run_dir, tmp_path):
    """unilegs-export --teacher: the actor (normaliser in the graph) as a contract ONNX file for its robot."""
    from unilegs.export.cli import main as export_main
    from unilegs.runtime.policy import OnnxPolicy
    from unilegs.training.train import latest_checkpoint

    ckpt = latest_checkpoint(run_dir)
    out = tmp_path / "teacher_go2.onnx"
    assert export_main([str(ckpt), "--teacher", "-o", str(out)]) == 0
    desc, act, _ = load_teacher(ckpt)
    policy = OnnxPolicy.load(out, desc)
    obs = np.random.default_rng(1).normal(size=(3, policy.obs_size)).astype(np.float32)
    for x in obs:
        np.testing.assert_allclose(policy(x), act(x[None])[0], atol=1e-5)


def test_init_refuses_a_file_that_is_no_teacher_checkpoint(tmp_path, capsys):
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"[env]\nnum_envs = 4\n")
    argv = ["teacher", "--robot", "go2", "--terrain", "flat", "--envs", "4", "--iterations", "1"]
    assert train_main([*argv, "--init", str(junk), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "not a readable teacher checkpoint" in err and "Traceback" not in err and len(err.splitlines()) == 1
    assert not list((tmp_path / "run").glob("model_*.pt"))


def test_set_overrides_one_value_and_is_recorded(tmp_path):
    out = tmp_path / "run"
    argv = ["teacher", "--robot", "go2", "--terrain", "flat", "--envs", "4", "--iterations", "1", "--out", str(out)]
    sets = ["--set", "algorithm.entropy_coef=0.002", "--set", "env.critic_frames=2", "--set", "terrain.kind='flat'"]
    assert train_main([*argv, *sets]) == 0
    cfg = tomllib.loads((out / "config.toml").read_text())
    assert cfg["algorithm"]["entropy_coef"] == 0.002 and cfg["env"]["critic_frames"] == 2
    assert cfg["env"]["num_envs"] == 4  # --envs and --set merge


@pytest.mark.parametrize(
    ("item", "says"),
    [
        ("algorithm.entropy_coeff=0.1", "entropy_coeff"),  # no such key
        ("algorithm.entropy_coef=lots", "entropy_coef"),  # a string for a number
        ("entropy_coef", "SECTION.KEY=VALUE"),
        ("algorithm..x=1", "SECTION.KEY=VALUE"),
        ("seed=5", "SECTION.KEY=VALUE"),  # the run's own keys are not config values
        ("algorithm.entropy_coef=nan", "not a finite number"),
    ],
)
def test_set_refuses_bad_items_in_one_line_and_writes_nothing(tmp_path, capsys, item, says):
    out = tmp_path / "run"
    argv = ["teacher", "--robot", "go2", "--terrain", "flat", "--envs", "4", "--iterations", "1", "--out", str(out)]
    assert train_main([*argv, "--set", item]) == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_set_with_resume_is_refused(run_dir, capsys):
    before = sorted(p.name for p in run_dir.iterdir())
    argv = ["teacher", "--robot", "go2", "--out", str(run_dir), "--resume", "--set", "algorithm.entropy_coef=0.0"]
    assert train_main(argv) == 2
    assert "--set with --resume" in capsys.readouterr().err
    assert sorted(p.name for p in run_dir.iterdir()) == before
