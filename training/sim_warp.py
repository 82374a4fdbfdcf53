"""``WarpSim``: MuJoCo Warp behind the calls of ``mujoco.batch.Batch`` that ``unilegs.training.sim.Simulator`` names.

Needs the ``warp`` extra (``pip install -e '.[warp]'``); only ``unilegs.training.sim.make_simulator`` imports this
module, and only for ``--engine warp``.

How the Batch semantics are kept on an engine that steps every world at once:

* **numpy views.** On Warp's ``cpu`` device a Warp array *is* host memory: ``bind`` and ``expand`` hand out zero-copy
  numpy views (float32, MuJoCo Warp's precision). On a GPU the env (numpy) cannot read device memory, so the views are
  host mirrors: before each call the state inputs and the expanded model fields go up, after it the fields go down.
  ``mirror=True`` forces that mode on the CPU, so its bookkeeping is tested without a GPU. ``torch_view`` gives the
  zero-copy torch tensor of a data field on its device (``wp.to_torch``) for code that stays on the device.
* **subsets.** ``forward`` / ``set_const`` / ``step`` of some ids run on every world (MuJoCo Warp has no world mask
  for them); the other worlds' bound fields and integration state are put back afterwards, so they look untouched,
  as in a Batch. ``reset`` uses MuJoCo Warp's own per-world reset masks.
* **per-world fields.** ``expand`` batches a model field over worlds as ``put_model(batch_sizes=...)`` does; a field
  that ``mj_setConst`` reads also batches the constants derived from it, so ``set_const`` can give each world its own.
* **diverged worlds.** A world whose state turns non-finite or huge (MuJoCo's mjMAXVAL), or whose contacts or
  constraints overflowed their buffers, gets its pre-call state back and is reported by ``SimulationError`` with its
  id, as a Batch reports a simulation whose warning counters rose.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np
import warp as wp

wp.config.log_level = wp.LOG_WARNING  # before mujoco_warp initialises Warp: no banner and module-load lines
import mujoco_warp as mjw  # noqa: E402

from unilegs.training.sim import SimulationError  # noqa: E402

MAXVAL = 1e10  # MuJoCo's mjMAXVAL: mj_checkPos / mj_checkVel / mj_checkAcc call a state beyond it diverged
# the integration state: what a world must get back to look untouched by a step
STATE = ("qpos", "qvel", "act", "qacc_warmstart", "time")
# data fields a caller may write (a Batch's state rows); every other bound field is an output, read-only
INPUTS = frozenset(STATE) | {"ctrl", "qfrc_applied", "xfrc_applied", "mocap_pos", "mocap_quat"}
# buffer overflows that drop contacts or constraints (the solver's iteration limit is not one: it is the setting)
_O = mjw.OverflowType
CAPACITY = int(_O.NEFC | _O.NJMAX_NNZ | _O.BROADPHASE | _O.NARROWPHASE | _O.CCD | _O.HFIELD)
# the model constants mj_setConst derives; batched with any per-world input of it, so each world gets its own
SETCONST_OUT = (
    "body_subtreemass",
    "body_invweight0",
    "dof_invweight0",
    "tendon_invweight0",
    "tendon_length0",
    "actuator_acc0",
    "cam_pos0",
    "cam_poscom0",
    "cam_mat0",
    "light_pos0",
    "light_poscom0",
    "light_dir0",
    "geom_aabb",
    "geom_rbound",
)


def cuda_device_count() -> int:
    wp.init()
    return int(wp.get_cuda_device_count())


def _contact_sizes(model: mujoco.MjModel) -> tuple[int, int]:
    """(nconmax, njmax) per world, sized for every collision geom of the robot touching the ground at once.

    Why not MuJoCo Warp's defaults: they guess from nv, and a fallen octopod has 17 geoms on the ground; an overflow
    drops contacts (reported here as a diverged world). A height field gives up to 4 contacts per geom pair."""
    floor = model.geom("floor").id
    colliding = int(np.count_nonzero((model.geom_contype | model.geom_conaffinity) != 0)) - 1
    per_geom = 4 if model.geom_type[floor] == mujoco.mjtGeom.mjGEOM_HFIELD else 2
    nconmax = max(32, per_geom * colliding)
    rows = 2 * (int(model.geom_condim.max()) - 1)  # pyramidal cone: 2 (condim - 1) rows per contact
    njmax = nconmax * rows + 2 * model.nv  # + joint limits and dof friction loss
    return nconmax, njmax


class WarpSim:
    """``nsim`` MuJoCo Warp worlds of ``model`` on ``device`` (``cpu``, ``cuda``, ``cuda:1``, ...)."""

    def __init__(self, model: mujoco.MjModel, nsim: int, device: str = "cpu", mirror: bool | None = None) -> None:
        wp.init()
        self._model, self._nsim = model, int(nsim)
        self.device = wp.get_device(device)
        self.mirror = (not self.device.is_cpu) if mirror is None else bool(mirror)
        self.nconmax, self.njmax = _contact_sizes(model)
        with wp.ScopedDevice(self.device):
            self.m = mjw.put_model(model)
            self.m.opt.warn_overflow = CAPACITY  # printing the solver's iteration limit every step would flood a run
            self.d = mjw.make_data(model, nworld=self._nsim, nconmax=self.nconmax, njmax=self.njmax)
        self._data: dict[str, np.ndarray] = {}  # bound data fields: name -> host array (view or mirror)
        self._fields: dict[str, np.ndarray] = {}  # expanded model fields: name -> host array
        for name in STATE:  # always at hand: a step of a subset and a diverged world restore them
            self._bind(name)

    # ---- the Batch calls ---------------------------------------------------------------------------------------------
    @property
    def model(self) -> mujoco.MjModel:
        return self._model

    @property
    def nsim(self) -> int:
        return self._nsim

    def bind(self, name: str) -> np.ndarray:
        """A live (nsim, ...) float32 array over a data field; outputs are read-only, as in a Batch."""
        return self._bind(name)

    def expand(self, name: str) -> np.ndarray:
        """Per-world values of model field ``name`` (initially the model's), live: write them, then call on."""
        if name in self._fields:
            return self._fields[name]
        derived = SETCONST_OUT if name in mujoco.MjModel._setconst_inputs else ()
        names = [name] + [n for n in derived if getattr(self.m, n).shape[0] == 1]  # not batched yet
        try:
            with wp.ScopedDevice(self.device):
                batched = mjw.put_model(self._model, batch_sizes=dict.fromkeys(names, self._nsim))
        except ValueError as e:  # a field MuJoCo Warp keeps shared by construction
            raise ValueError(f"model field {name!r} cannot have per-world values in MuJoCo Warp ({e})") from e
        for n in names:  # the other fields keep their arrays: views handed out earlier stay live
            setattr(self.m, n, getattr(batched, n))
        self._fields[name] = self._host(getattr(self.m, name), writable=True)
        return self._fields[name]

    def expanded(self, name: str) -> np.ndarray | None:
        """A read-only copy of model field ``name``'s per-world values (set_const's too), or None while it is shared."""
        arr = getattr(self.m, name, None)
        if not isinstance(arr, wp.array) or arr.shape[0] != self._nsim or self._nsim == 1:
            return None
        out = self._fields[name].copy() if name in self._fields and self.mirror else arr.numpy().copy()
        out.flags.writeable = False
        return out

    def step(self, ids: Any = None, nstep: int = 1, stage: int = 0) -> None:
        """``nstep`` physics steps of worlds ``ids`` (default all); then, with ``stage``, a forward at the new state."""

        def run() -> None:
            for _ in range(int(nstep)):
                mjw.step(self.m, self.d)
            if int(stage):  # mjtStage: 0 is mjSTAGE_NONE
                mjw.forward(self.m, self.d)

        self._call(run, ids, check=True)

    def forward(self, ids: Any = None, stage: int = 3) -> None:
        """``mj_forward`` of worlds ``ids``: their bound outputs then describe their current state."""
        if int(stage):  # mjtStage: 0 is mjSTAGE_NONE
            self._call(lambda: mjw.forward(self.m, self.d), ids)

    def reset(self, ids: Any = None, keyframe: Any = -1, stage: int = 3) -> None:
        """Worlds ``ids`` to the model's defaults (``keyframe`` -1) or to keyframes; a forward unless ``stage`` 0."""
        sel = self._ids(ids)
        keys = np.full(self._nsim, -1, dtype=np.int32)
        keys[sel] = np.broadcast_to(np.asarray(keyframe, dtype=np.int32), sel.shape)
        default = np.zeros(self._nsim, dtype=bool)
        default[sel] = keys[sel] < 0

        def run() -> None:
            if default.any():
                mjw.reset_data(self.m, self.d, reset=wp.array(default, dtype=bool))
            if (keys >= 0).any():
                mjw.reset_data_keyframe(self.m, self.d, wp.array(keys, dtype=int))
            if int(stage):  # mjtStage: 0 is mjSTAGE_NONE
                mjw.forward(self.m, self.d)

        self._call(run, sel)

    def set_const(self, ids: Any = None) -> None:
        """``mj_setConst`` after writing masses, inertias, CoMs or armatures of worlds ``ids``."""
        self._call(lambda: mjw.set_const(self.m, self.d), ids)

    def torch_view(self, name: str) -> Any:
        """The zero-copy torch tensor of data field ``name`` on the simulation's device (``wp.to_torch``)."""
        return wp.to_torch(getattr(self.d, name))

    # ---- internals ---------------------------------------------------------------------------------------------------
    def _ids(self, ids: Any) -> np.ndarray:
        if ids is None:
            return np.arange(self._nsim)
        sel = np.unique(np.asarray(ids, dtype=np.int64).ravel())
        if len(sel) and (sel[0] < 0 or sel[-1] >= self._nsim):
            raise IndexError(f"simulation ids must be in [0, {self._nsim}), got {sel[0]}..{sel[-1]}")
        return sel

    def _host(self, arr: wp.array, writable: bool) -> np.ndarray:
        host = arr.numpy().copy() if self.mirror else arr.numpy()  # numpy() of a CPU array is a view of its memory
        if not writable:
            host.flags.writeable = False
        return host

    def _bind(self, name: str) -> np.ndarray:
        if name not in self._data:
            arr = getattr(self.d, name, None)
            if not isinstance(arr, wp.array) or arr.shape[0] != self._nsim:
                raise ValueError(f"{name!r} is not a per-world data field of MuJoCo Warp")
            self._data[name] = self._host(arr, writable=name in INPUTS)
        return self._data[name]

    def _push(self) -> None:
        """Mirror mode: the host's inputs and per-world model fields to the device."""
        for name, host in self._data.items():
            if name in INPUTS:
                getattr(self.d, name).assign(host)
        for name, host in self._fields.items():
            getattr(self.m, name).assign(host)

    def _pull(self, rows: np.ndarray) -> None:
        """Mirror mode: the device's bound fields of worlds ``rows`` to the host."""
        for name, host in self._data.items():
            host.flags.writeable = True
            host[rows] = getattr(self.d, name).numpy()[rows]
            host.flags.writeable = name in INPUTS

    def _device_rows(self, rows: np.ndarray) -> dict[str, np.ndarray]:
        return {n: getattr(self.d, n).numpy()[rows].copy() for n in self._data}

    def _put_rows(self, saved: dict[str, np.ndarray], rows: np.ndarray) -> None:
        """Zero-copy mode: write saved rows back into the device arrays (host memory on the CPU)."""
        for n, v in saved.items():
            view = getattr(self.d, n).numpy()
            view[rows] = v

    def _diverged(self) -> np.ndarray:
        """Worlds whose state is non-finite or beyond mjMAXVAL, or whose buffers overflowed in the call."""
        bad = np.zeros(self._nsim, dtype=bool)
        for n in ("qpos", "qvel", "qacc"):
            v = getattr(self.d, n).numpy()
            bad |= ~(np.abs(v) < MAXVAL).all(axis=1)
        over = self.d.overflow.numpy()
        bad |= (over & CAPACITY) != 0
        if bad.any():  # the bits are sticky: clear them so the next call reports only its own
            with wp.ScopedDevice(self.device):
                self.d.overflow.assign(over & ~CAPACITY)
        return bad

    def _call(self, run: Callable[[], None], ids: Any, check: bool = False) -> None:
        """Run ``run`` on all worlds; the worlds outside ``ids`` (and diverged ones) keep their pre-call fields."""
        sel = self._ids(ids)
        keep = np.ones(self._nsim, dtype=bool)
        keep[sel] = False
        with wp.ScopedDevice(self.device):
            if self.mirror:
                self._push()  # the device now holds what the host holds; the host keeps the pre-call values
                run()
                ok = ~keep & ~self._diverged() if check else ~keep
                self._pull(np.flatnonzero(ok))
                bad = np.flatnonzero(~keep & ~ok)
            else:
                rows = np.arange(self._nsim) if check else np.flatnonzero(keep)
                saved = self._device_rows(rows) if len(rows) else {}
                run()
                bad = np.flatnonzero(self._diverged() & ~keep) if check else np.zeros(0, dtype=np.int64)
                back = np.flatnonzero(keep | np.isin(np.arange(self._nsim), bad)) if check else rows
                if len(back):
                    self._put_rows({n: v[np.searchsorted(rows, back)] for n, v in saved.items()}, back)
        if len(bad):
            raise SimulationError(bad, f"MuJoCo Warp: {len(bad)} world(s) diverged or overflowed and kept their state")
