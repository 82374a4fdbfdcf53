"""``--engine warp`` against ``mujoco.batch`` on the CPU: parity at a converged solver for every robot, statistical
agreement at the training solver, per-world randomisation applied exactly, subset resets / forwards / steps, diverged
worlds, the GPU's host-mirror mode, zero-copy torch views, and ``unilegs-train teacher --engine warp`` end to end.

Skipped without the warp extra. Kernels compile once per machine into ``WARP_CACHE_PATH`` (CI keeps it in its run
folder); the first run here pays that compile.
"""

from __future__ import annotations

import tomllib

import mujoco
import mujoco.batch
import numpy as np
import pytest
import torch

pytest.importorskip("mujoco_warp", reason="the warp extra is not installed (pip install -e '.[warp]')")

from unilegs.binding import RobotBinding, as_index  # noqa: E402
from unilegs.mjcf import build_model, home_qpos  # noqa: E402
from unilegs.robot import available_robots, load_robot  # noqa: E402
from unilegs.training.cli import train_main  # noqa: E402
from unilegs.training.env import LocomotionEnv  # noqa: E402
from unilegs.training.presets import load_config  # noqa: E402
from unilegs.training.sim import SimulationError  # noqa: E402
from unilegs.training.sim_warp import WarpSim  # noqa: E402

pytestmark = pytest.mark.warp


def converged(model: mujoco.MjModel) -> mujoco.MjModel:
    """The same model with a solver run to convergence: what is left between the engines is float32 vs float64."""
    model.opt.iterations, model.opt.ls_iterations, model.opt.tolerance = 100, 50, 1e-10
    return model


def start(sims, desc, model, n, seed=0) -> None:
    """The same standing pose with joint noise in every engine's worlds."""
    rng = np.random.default_rng(seed)
    b = RobotBinding.of(model, desc)
    q0 = np.tile(home_qpos(desc, model), (n, 1))
    q0[:, as_index(b.qpos)] += rng.uniform(-0.1, 0.1, (n, desc.num_joints))
    for s in sims:
        s.reset(None, stage=0)
        s.bind("qpos")[:] = q0
        s.bind("qvel")[:] = 0.0
        s.forward()


def pd_steps(sims, desc, model, steps: int) -> None:
    """Each engine tracks the default pose with the description's PD, closed on its own state."""
    b = RobotBinding.of(model, desc)
    qi, vi, ai = as_index(b.qpos), as_index(b.dof), as_index(b.actuator)
    for _ in range(steps):
        for s in sims:
            q, dq = s.bind("qpos")[:, qi], s.bind("qvel")[:, vi]
            tau = desc.kp * (desc.default_pose - q) - desc.kd * dq
            s.bind("ctrl")[:, ai] = np.clip(tau, -desc.torque_limit, desc.torque_limit)
            s.step()


@pytest.mark.parametrize("robot", available_robots())
def test_converged_solver_matches_mujoco_c_after_200_steps(robot):
    desc = load_robot(robot)
    model = converged(build_model(desc))
    n = 2
    batch, warp = mujoco.batch.Batch(model, n, nthread=1), WarpSim(model, n)
    start([batch, warp], desc, model, n)
    pd_steps([batch, warp], desc, model, 200)
    err = np.abs(batch.bind("qpos") - warp.bind("qpos")).max()
    assert err < 1e-5, f"{robot}: max |qpos difference| {err:.2e} after 200 steps"
    # and the robot did something: it settled from the drop onto its feet, the feet touch the ground
    assert np.abs(batch.bind("qvel")).max() < 1.0 and (batch.bind("qpos")[:, 2] > 0.5 * desc.base_height).all()


def test_per_world_parameters_are_applied_exactly():
    """Different mass, friction, damping and armature per world: each world steps as MuJoCo C with that world's model,
    and set_const's derived constants are that world's (float32 of MuJoCo's float64)."""
    desc = load_robot("go2")
    model = converged(build_model(desc))
    n = 3
    warp = WarpSim(model, n)
    floor, trunk = model.geom("floor").id, model.body("base").id
    mass, friction = warp.expand("body_mass"), warp.expand("geom_friction")
    damping, armature = warp.expand("dof_damping"), warp.expand("dof_armature")
    values = [(1.0, 1.0, 0.1, 0.01), (1.5, 0.4, 1.0, 0.02), (0.7, 1.2, 2.5, 0.005)]  # mass x, friction, damping, arm.
    models = []
    for i, (ms, fr, dmp, arm) in enumerate(values):
        mi = converged(build_model(desc))
        mi.body_mass[trunk] *= ms
        mi.geom_friction[floor, 0] = fr
        mi.dof_damping[6:] = dmp
        mi.dof_armature[6:] = arm
        mujoco.mj_setConst(mi, mujoco.MjData(mi))
        mass[i], friction[i], damping[i], armature[i] = mi.body_mass, mi.geom_friction, mi.dof_damping, mi.dof_armature
        models.append(mi)
    warp.set_const(np.arange(n))
    for i, mi in enumerate(models):
        for field in ("body_subtreemass", "dof_invweight0", "body_invweight0"):
            got, want = warp.expanded(field)[i], getattr(mi, field)
            np.testing.assert_allclose(got.reshape(want.shape), want, rtol=2e-6, err_msg=f"world {i} {field}")
    refs = [mujoco.batch.Batch(mi, 1, nthread=1) for mi in models]
    start([warp], desc, model, n)
    q0, v0 = warp.bind("qpos").astype(np.float64), warp.bind("qvel").astype(np.float64)
    for i, r in enumerate(refs):
        r.reset(None, stage=0)
        r.bind("qpos")[:] = q0[i]
        r.bind("qvel")[:] = v0[i]
        r.forward()
    for _ in range(100):
        warp.step()
        for r in refs:
            r.step()
    final = np.stack([r.bind("qpos")[0] for r in refs])
    err = np.abs(final - warp.bind("qpos")).max(axis=1)
    assert (err < 1e-5).all(), f"per-world max |qpos difference| {err}"
    spread = np.abs(final[1:] - final[0]).max()
    assert spread > 1e-3, "the parameters made no difference: the test cannot tell worlds apart"


@pytest.mark.parametrize("mirror", [False, True], ids=["zero-copy", "host-mirror"])
def test_subset_reset_forward_and_step_leave_the_other_worlds_alone(mirror):
    desc = load_robot("go2")
    model = build_model(desc)
    n = 4
    sim = WarpSim(model, n, mirror=mirror)
    start([sim], desc, model, n)
    pd_steps([sim], desc, model, 5)
    names = ("qpos", "qvel", "sensordata", "site_xpos")
    before = {k: sim.bind(k).copy() for k in names}
    sim.reset([1, 3], stage=mujoco.mjtStage.mjSTAGE_NONE)
    qpos = sim.bind("qpos")
    np.testing.assert_array_equal(qpos[[1, 3]], np.tile(model.qpos0, (2, 1)).astype(np.float32))
    assert (sim.bind("qvel")[[1, 3]] == 0).all()
    for k in names:
        np.testing.assert_array_equal(sim.bind(k)[[0, 2]], before[k][[0, 2]], err_msg=f"reset touched {k}")
    for k in ("qpos", "qvel", "ctrl", "qacc_warmstart"):  # world 1 takes world 0's state and inputs
        sim.bind(k)[1] = sim.bind(k)[0]
    sim.forward([1])
    assert (sim.bind("sensordata")[3] == 0).all() and (sim.bind("site_xpos")[0] == before["site_xpos"][0]).all()
    sim.forward([0])  # the same state in both: the same outputs, computed for each world that was asked
    for k in ("sensordata", "site_xpos"):
        np.testing.assert_array_equal(sim.bind(k)[1], sim.bind(k)[0], err_msg=k)
        assert not np.array_equal(sim.bind(k)[0], before[k][0]), f"forward([0]) did not recompute {k}"
    mid = {k: sim.bind(k).copy() for k in names}
    sim.step([2])
    assert not np.array_equal(sim.bind("qpos")[2], mid["qpos"][2])
    for k in names:
        np.testing.assert_array_equal(sim.bind(k)[[0, 1, 3]], mid[k][[0, 1, 3]], err_msg=f"step([2]) moved {k}")


def test_host_mirror_mode_steps_exactly_as_zero_copy():
    """The GPU path's bookkeeping (upload before, download after each call), run on the CPU: same bits."""
    desc = load_robot("go2")
    model = build_model(desc)
    sims = [WarpSim(model, 3, mirror=False), WarpSim(model, 3, mirror=True)]
    for s in sims:
        s.expand("geom_friction")[:, model.geom("floor").id, 0] = [0.4, 0.8, 1.2]
    start(sims, desc, model, 3)
    pd_steps(sims, desc, model, 30)
    np.testing.assert_array_equal(sims[0].bind("qpos"), sims[1].bind("qpos"))
    np.testing.assert_array_equal(sims[0].bind("sensordata"), sims[1].bind("sensordata"))


def test_diverged_world_keeps_its_state_and_is_reported():
    desc = load_robot("go2")
    model = build_model(desc)
    sim = WarpSim(model, 3)
    start([sim], desc, model, 3)
    sim.bind("qvel")[2, 6:] = 1e12  # beyond mjMAXVAL: MuJoCo calls this diverged
    before = sim.bind("qpos").copy(), sim.bind("qvel").copy()
    with pytest.raises(SimulationError) as e:
        sim.step()
    assert list(e.value.ids) == [2]
    np.testing.assert_array_equal(sim.bind("qpos")[2], before[0][2])
    np.testing.assert_array_equal(sim.bind("qvel")[2], before[1][2])
    assert not np.array_equal(sim.bind("qpos")[:2], before[0][:2])  # the others stepped


def test_torch_view_is_zero_copy_and_bad_fields_are_refused():
    sim = WarpSim(build_model(load_robot("go2")), 2)
    t = sim.torch_view("qpos")
    assert isinstance(t, torch.Tensor) and t.shape == sim.bind("qpos").shape
    t[1, 0] = 4.5
    assert sim.bind("qpos")[1, 0] == 4.5
    with pytest.raises(ValueError, match="not a per-world data field"):
        sim.bind("nefc_total")
    with pytest.raises(ValueError, match="cannot have per-world values"):
        sim.expand("body_parentid")
    out = sim.bind("sensordata")
    with pytest.raises(ValueError, match="read-only"):
        out[0, 0] = 1.0


def _rollout(engine: str, steps: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-env return, mean trunk height and fall flag of a fixed noisy standing policy, training settings."""
    desc = load_robot("go2")
    cfg = load_config("cpu", {"env": {"num_envs": n, "nthread": 1, "engine": engine}, "terrain": {"kind": "flat"}})
    env = LocomotionEnv(desc, cfg, seed=4)
    rng = np.random.default_rng(7)
    ret, height, fell = np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool)
    for _ in range(steps):
        a = env.init_action + rng.normal(0.0, 0.3, (n, env.num_actions))
        _, r, done, extras = env.step(torch.from_numpy(a.astype(np.float32)))
        alive = ~fell
        ret[alive] += r.numpy()[alive]
        height[alive] += env.last_state["base_height"][alive]
        fell |= done.numpy().astype(bool) & (extras["time_outs"].numpy() == 0)
    return ret, height / steps, fell


def test_training_solver_rollouts_agree_statistically():
    """At the training solver (10 iterations) float32 and float64 drift apart step by step, and a rollout is chaotic
    (one contact made a step earlier changes an episode), so the claim is statistical: with the same seeds,
    randomisation, noise and actions, the per-env returns and trunk heights of a 2 s rollout of 48 envs agree in
    distribution (means within 3 standard errors + 2 %, trunk height mean and spread within 5 mm, falls within 10 %
    of the envs), and the typical env (the median of the paired differences) within 1 % of the mean return."""
    n, steps = 48, 100
    rb, hb, fb = _rollout("batch", steps, n)
    rw, hw, fw = _rollout("warp", steps, n)
    se = np.sqrt((rb.var(ddof=1) + rw.var(ddof=1)) / n)
    assert abs(rb.mean() - rw.mean()) < 3 * se + 0.02 * abs(rb.mean()), (rb.mean(), rw.mean(), se)
    assert abs(hb.mean() - hw.mean()) < 0.005, (hb.mean(), hw.mean())
    assert abs(hb.std() - hw.std()) < 0.005, (hb.std(), hw.std())
    assert abs(int(fb.sum()) - int(fw.sum())) <= max(2, n // 10), (fb.sum(), fw.sum())
    assert np.median(np.abs(rb - rw)) < 0.01 * np.abs(rb).mean(), np.median(np.abs(rb - rw))


@pytest.mark.timeout(900)  # the first run compiles the height-field collision kernels too (mixed terrain)
def test_unilegs_train_teacher_engine_warp_end_to_end(tmp_path, capsys):
    out = tmp_path / "run"
    rc = train_main(
        ["teacher", "--robot", "go2", "--engine", "warp", "--device", "cpu", "--envs", "64", "--iterations", "2"]
        + ["--out", str(out)]
    )
    assert rc == 0, capsys.readouterr().err
    assert sorted(p.name for p in out.glob("model_*.pt")) == ["model_0.pt", "model_1.pt"]
    env_cfg = tomllib.loads((out / "config.toml").read_text())["env"]
    assert env_cfg["engine"] == "warp" and env_cfg["device"] == "cpu" and env_cfg["num_envs"] == 64
    assert "64 envs" in capsys.readouterr().out


def test_collect_engine_warp_gathers_pairs_on_warp(monkeypatch):
    """Collection on the same simulator a GPU run trains on: the teacher acts, MuJoCo Warp steps the envs."""
    import unilegs.training.env as env_module
    from unilegs.training.distill import collect

    made = []

    def spy(model, nsim, env_cfg):
        sim = make_simulator(model, nsim, env_cfg)
        made.append(type(sim))
        return sim

    make_simulator = env_module.make_simulator
    monkeypatch.setattr(env_module, "make_simulator", spy)
    data = collect("models/teachers/a1/model_799.pt", pairs=64, num_envs=16, engine="warp", device="cpu")
    assert made == [WarpSim]
    assert data.robot == "a1" and data.obs.shape[0] == 64 and np.isfinite(data.obs).all()
    assert np.all(np.abs(data.actions) <= 1.0)
