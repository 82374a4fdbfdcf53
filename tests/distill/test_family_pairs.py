"""Collection over a morphology family: every sample keeps its own variant's descriptor, through the file and into
the loss; pairs files of format 1 (before families) still load, and a file this version cannot read says so."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from unilegs.contract import initial_action
from unilegs.robot import load_robot
from unilegs.training import env as env_module
from unilegs.training.distill import DATA_FORMAT, RobotData, _loss, _split, distill, rollout_pairs
from unilegs.training.evaluate import eval_config
from unilegs.training.students import base_descriptor, joint_descriptor


class RecordingEnv(env_module.LocomotionEnv):
    """The training env, noting each env's variant whenever it hands out observations."""

    instances: list = []

    def __init__(self, *args, **kwargs) -> None:
        self.seen: list[np.ndarray] = []
        super().__init__(*args, **kwargs)
        RecordingEnv.instances.append(self)

    def get_observations(self):
        self.seen.append(self.variant.copy())
        return super().get_observations()

    def step(self, actions):
        out = super().step(actions)
        self.seen.append(self.variant.copy())
        return out


@pytest.fixture(scope="module")
def family_data():
    a1 = load_robot("a1")
    cfg = eval_config("flat")
    cfg["family"].update(enabled=True, count=4, held_out_count=1)
    cfg["randomization"]["resample_on_reset"] = True  # resets redraw the variant
    cfg["env"]["episode_length_s"] = 0.2  # 10 steps: every env runs several variants during the collection
    a0 = initial_action(a1).astype(np.float32)

    def hold(obs):
        return np.tile(a0, (len(obs), 1))

    mp = pytest.MonkeyPatch()
    mp.setattr(env_module, "LocomotionEnv", RecordingEnv)
    RecordingEnv.instances = []
    try:
        data = rollout_pairs(a1, hold, hold, 8 * 30, 8, seed=0, cfg=cfg)
    finally:
        mp.undo()
    return data, RecordingEnv.instances[-1]


def test_each_sample_keeps_its_variants_descriptor(family_data):
    data, env = family_data
    seen = np.concatenate(env.seen)[: len(data.obs)]
    np.testing.assert_array_equal(data.variant, seen)
    assert (np.stack(env.seen)[:30] != env.seen[0]).any()  # envs changed variant during the collection
    for k, v in enumerate(env.morph.variants):
        np.testing.assert_array_equal(data.joint_desc[k], joint_descriptor(v))
        np.testing.assert_array_equal(data.base_desc[k], base_descriptor(v))
    assert len(np.unique(data.variant)) == 4


def test_the_file_keeps_them_and_the_loss_reads_them(family_data, tmp_path):
    data, _ = family_data
    data.save(tmp_path / "a1.npz")
    back = RobotData.load(tmp_path / "a1.npz")
    for key in ("obs", "actions", "variant", "base_desc", "joint_desc"):
        np.testing.assert_array_equal(getattr(back, key), getattr(data, key), err_msg=key)
    train, _ = _split(back, 0.1, np.random.default_rng(0))
    model = torch.nn.Module()
    captured = {}

    def student(base, joints, bd, jd):
        captured["jd"] = jd
        return torch.zeros(base.shape[0], joints.shape[1])

    model.forward = student  # type: ignore[method-assign]
    _loss(model, train, slice(None))
    np.testing.assert_array_equal(captured["jd"].numpy(), back.joint_desc[train.variant.numpy()])
    res = distill([back], kind="mlp", epochs=1, batch_size=64, hparams={"hidden": (16,)}, log=lambda *_: None)
    assert np.isfinite(res.best_val)


def test_format_1_files_still_load_with_the_robots_descriptor(tmp_path):
    obs, actions = np.zeros((5, 225), np.float32), np.zeros((5, 12), np.float32)
    np.savez_compressed(tmp_path / "old.npz", robot="a1", obs=obs, actions=actions)  # before families
    old = RobotData.load(tmp_path / "old.npz")
    variant, base, joints = old.descriptors()
    assert old.variant is None and variant.tolist() == [0] * 5
    np.testing.assert_array_equal(joints[0], joint_descriptor(load_robot("a1")))
    old.save(tmp_path / "new.npz")
    with np.load(tmp_path / "new.npz") as z:
        assert int(z["format"]) == DATA_FORMAT


@pytest.mark.parametrize(
    ("change", "says"),
    [
        ({"format": 3}, "format 3 is newer"),
        ({"variant": np.full(5, 7, np.int32)}, "variant indices"),
        ({"joint_desc": np.zeros((1, 12, 5), np.float32)}, "descriptors of shape"),
    ],
)
def test_a_pairs_file_that_does_not_fit_is_one_line(tmp_path, change, says):
    good = RobotData("a1", np.zeros((5, 225), np.float32), np.zeros((5, 12), np.float32))
    good.save(tmp_path / "good.npz")
    with np.load(tmp_path / "good.npz") as z:
        fields = dict(z)
    np.savez_compressed(tmp_path / "bad.npz", **(fields | change))
    with pytest.raises(ValueError, match=says) as e:
        RobotData.load(tmp_path / "bad.npz")
    assert "\n" not in str(e.value)


def test_dagger_drives_each_env_with_its_own_variants_descriptor(monkeypatch):
    """DAgger over a family: the student that drives the rollout is given, per env, the descriptor of the variant that
    env runs, the same one the sample is stored with (not the robot's own for every env)."""
    import unilegs.training.distill as distill_module
    import unilegs.training.evaluate as evaluate_module
    from unilegs.training.distill import DistillResult, dagger
    from unilegs.training.students import make_student

    a1 = load_robot("a1")
    cfg = eval_config("flat")
    cfg["family"].update(enabled=True, count=4, held_out_count=1)
    cfg["randomization"]["resample_on_reset"] = True
    cfg["env"]["episode_length_s"] = 0.2  # envs change variant during the rollout
    a0 = initial_action(a1).astype(np.float32)

    def hold(obs):
        return np.tile(a0, (len(obs), 1))

    monkeypatch.setattr(evaluate_module, "load_teacher", lambda ckpt: (a1, hold, cfg))
    monkeypatch.setattr(distill_module, "distill", lambda data, model=None, **kw: DistillResult(model))  # no retraining
    student = make_student("mlp", hidden=(16,))
    given: list[tuple[torch.Tensor, torch.Tensor]] = []
    student.register_forward_pre_hook(lambda m, args: given.append((args[2].clone(), args[3].clone())))
    start = RobotData("a1", np.zeros((4, 225), np.float32), np.zeros((4, 12), np.float32))
    pairs, envs = 8 * 30, 8
    _, (data,) = dagger(student, [start], {"a1": "-"}, 1, pairs, envs, 1, 64, 1e-3, log=lambda *_: None)
    base = torch.cat([b for b, _ in given]).numpy()[:pairs]
    joints = torch.cat([j for _, j in given]).numpy()[:pairs]
    which = data.variant[len(start.obs) :]  # the rollout's samples, in the order the student acted on them
    np.testing.assert_array_equal(joints, data.joint_desc[which])
    np.testing.assert_array_equal(base, data.base_desc[which])
    assert len(np.unique(which)) > 1 and not np.allclose(joints, joint_descriptor(a1))
