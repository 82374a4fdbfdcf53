"""The HAL lifecycle on every backend: each legal path works and every illegal transition is refused the same way
(``HalStateError``), DAMPING latches until close, close is idempotent, damp never raises."""

from __future__ import annotations

import uuid

import numpy as np
import pytest
from test_can import NAMES as CAN_NAMES  # noqa: I001  (sibling test modules)
from test_can import config as can_config
from test_go2_zenoh import ISAAC_NAMES, FakeRobot, free_port

from unilegs.hal.base import HalStateError, JointCommand, Lifecycle
from unilegs.hal.can.backend import CanHal
from unilegs.hal.can.emulator import MitMotorEmulator
from unilegs.hal.go2.backend import Go2Hal
from unilegs.hal.go2.transport import ZenohOptions
from unilegs.hal.sim import SimHal
from unilegs.robot import load_robot


def hold(n: int, kp: float = 5.0) -> JointCommand:
    z = np.zeros(n)
    return JointCommand(q=z.copy(), dq=z.copy(), kp=np.full(n, kp), kd=np.full(n, 0.5), tau_ff=z.copy())


@pytest.fixture(params=["sim", "go2", "can"])
def backend(request):
    """(a fresh, unopened HAL, its joint count); the robot/bus behind it lives for the test."""
    closers = []
    if request.param == "sim":
        hal, n = SimHal(load_robot("go2"), realtime=False), 12
    elif request.param == "go2":
        robot = FakeRobot(free_port())
        closers.append(robot.close)
        hal, n = Go2Hal(ISAAC_NAMES, ZenohOptions(port=robot.opts.port), connect_timeout_s=3.0), 12
    else:
        channel = f"unilegs-lifecycle-{uuid.uuid4().hex}"
        hal = CanHal(CAN_NAMES, can_config(channel))
        emu = MitMotorEmulator(channel, {mid: hal.ranges[i] for i, mid in enumerate(hal.ids)}, watchdog_s=0.5)
        closers.append(emu.close)
        n = len(CAN_NAMES)
    yield hal, n
    hal.close()
    for close in closers:
        close()


def test_illegal_transitions_are_refused_and_damping_latches(backend):
    hal, n = backend
    assert hal.lifecycle is Lifecycle.UNCONFIGURED
    for call in (hal.enable, lambda: hal.write(hold(n))):  # nothing opened yet
        with pytest.raises(HalStateError):
            call()
    hal.damp()  # a no-op before open, never an error
    assert hal.lifecycle is Lifecycle.UNCONFIGURED
    hal.open()
    assert hal.lifecycle is Lifecycle.INACTIVE and hal.read() is not None
    for call in (hal.open, lambda: hal.write(hold(n))):  # open twice; commands before enable
        with pytest.raises(HalStateError):
            call()
    hal.enable()
    assert hal.lifecycle is Lifecycle.ACTIVE
    for call in (hal.open, hal.enable):
        with pytest.raises(HalStateError):
            call()
    hal.write(hold(n))
    hal.damp()
    assert hal.lifecycle is Lifecycle.DAMPING
    hal.write(hold(n))  # ignored: damping latches
    hal.damp()
    for call in (hal.open, hal.enable):  # no way back to ACTIVE
        with pytest.raises(HalStateError):
            call()
    assert hal.lifecycle is Lifecycle.DAMPING
    hal.close()
    hal.close()  # idempotent
    assert hal.lifecycle is Lifecycle.FINALIZED
    hal.damp()
    for call in (hal.open, hal.enable, lambda: hal.write(hold(n))):
        with pytest.raises(HalStateError):
            call()
    assert hal.lifecycle is Lifecycle.FINALIZED


def test_close_from_inactive_finalizes(backend):
    hal, _ = backend
    hal.open()
    hal.close()
    assert hal.lifecycle is Lifecycle.FINALIZED
