"""Go2 over real zenoh sessions on loopback: a two-process wire round trip, Go2Hal against a fake robot, ACL, TLS."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest
import zenoh
from waiting import wait_until  # noqa: I001  (tests/hal/waiting.py)

from unilegs.hal.base import HalError, HalStateError, JointCommand, Lifecycle
from unilegs.hal.go2.backend import Go2Hal, sdk_index_map
from unilegs.hal.go2.messages import GO2_MOTOR_NAMES, LowCmd, LowState, Remote
from unilegs.hal.go2.transport import ZenohOptions, build_config, open_session

zenoh.init_log_from_env_or("error")

# Isaac Gym / URDF order: FL, FR, RL, RR. Description joint i -> SDK slot ISAAC_TO_SDK[i].
ISAAC_NAMES = [f"{leg}_{j}_joint" for leg in ("FL", "FR", "RL", "RR") for j in ("hip", "thigh", "calf")]
ISAAC_TO_SDK = [3, 4, 5, 0, 1, 2, 9, 10, 11, 6, 7, 8]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class FakeRobot:
    """Plays zenoh-bridge-dds on the robot: serves loopback, publishes LowState, records every LowCmd it gets."""

    def __init__(self, port: int, prefix: str | None = None, rate_hz: float = 200.0) -> None:
        self.opts = ZenohOptions(serve=True, port=port, prefix=prefix)
        self.session = open_session(self.opts)
        self.pub = self.session.declare_publisher(self.opts.lowstate_key)
        self.cmds: list[bytes] = []
        self.sub = self.session.declare_subscriber(
            self.opts.lowcmd_key, lambda s: self.cmds.append(s.payload.to_bytes())
        )
        self.state = LowState.go2()
        self.state.q[:] = 0.1 * np.arange(20)  # slot i reads 0.1 i
        self.state.foot_force[:] = (100, 0, 100, 0)  # FR, FL, RR, RL
        self.state.remote = Remote.pressing("start", ly=0.5)
        self.inject: list[bytes] = []  # raw payloads sent instead of the next frames
        self.publishing = True
        self.bad_only = False
        self._period = 1.0 / rate_hz
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        t0 = time.monotonic()
        while not self._stop.wait(self._period):
            if self.inject:
                self.pub.put(self.inject.pop(0))
            elif self.publishing:
                # a Go2's tick is its ms clock (the HAL's link supervision maps it onto ours), strictly increasing
                self.state.tick = max(self.state.tick + 1, int((time.monotonic() - t0) * 1e3))
                frame = bytearray(self.state.encode())
                if self.bad_only:
                    frame[-1] ^= 0xFF
                self.pub.put(bytes(frame))

    def decoded_cmds(self) -> list[LowCmd]:
        return [LowCmd.decode(p) for p in list(self.cmds)]

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        self.session.close()


@pytest.fixture
def robot():
    r = FakeRobot(free_port())
    yield r
    r.close()


@pytest.fixture
def hal_factory():
    hals: list[Go2Hal] = []

    def make(port: int, **kw) -> Go2Hal:
        kw.setdefault("connect_timeout_s", 3.0)
        h = Go2Hal(kw.pop("names", ISAAC_NAMES), ZenohOptions(port=port, prefix=kw.pop("prefix", None)), **kw)
        hals.append(h)
        return h

    yield make
    for h in hals:
        h.close()


def cmd(q, kp=20.0, kd=0.5) -> JointCommand:
    n = len(q)
    z = np.zeros(n)
    return JointCommand(q=np.asarray(q, float), dq=z, kp=np.full(n, kp), kd=np.full(n, kd), tau_ff=z.copy())


# ---- wire round trip between two processes ---------------------------------------------------------------------------

ROBOT_SCRIPT = textwrap.dedent(
    """
    import sys, time, zenoh
    from unilegs.hal.go2.messages import LowCmd, LowState
    from unilegs.hal.go2.transport import ZenohOptions, open_session
    zenoh.init_log_from_env_or("error")
    opts = ZenohOptions(serve=True, port=int(sys.argv[1]))
    s = open_session(opts)
    got = []
    s.declare_subscriber(opts.lowcmd_key, lambda smp: got.append(smp.payload.to_bytes()))
    pub = s.declare_publisher(opts.lowstate_key)
    st = LowState.go2()
    st.q[:12] = [0.01 * i for i in range(12)]
    st.quaternion[:] = (0.5, 0.5, 0.5, 0.5)
    end = time.monotonic() + 8
    while not got and time.monotonic() < end:
        st.tick += 1
        pub.put(st.encode())
        time.sleep(0.005)
    if got:
        c = LowCmd.decode(got[0])  # validates size, header, head, crc
        print("LOWCMD", got[0].hex(), float(c.kp[7]), flush=True)
    s.close()
    """
)


def test_wire_round_trip_between_two_processes(tmp_path):
    port = free_port()
    script = tmp_path / "robot.py"
    script.write_text(ROBOT_SCRIPT)
    proc = subprocess.Popen([sys.executable, str(script), str(port)], stdout=subprocess.PIPE, text=True)
    try:
        opts = ZenohOptions(port=port)
        states: list[bytes] = []
        with open_session(opts) as s:
            s.declare_subscriber(opts.lowstate_key, lambda smp: states.append(smp.payload.to_bytes()))
            assert wait_until(lambda: states, 8.0), "no LowState from the robot process"
            raw = states[0]
            st = LowState.decode(raw)
            # Byte-exact: the same frame built here encodes to exactly the received bytes.
            ref = LowState.go2()
            ref.q[:12] = [0.01 * i for i in range(12)]
            ref.quaternion[:] = (0.5, 0.5, 0.5, 0.5)
            ref.tick = st.tick
            assert len(raw) == 1180 and ref.encode() == raw
            out = LowCmd.go2()
            out.q[:12] = st.q[:12] * 2
            out.kp[:12] = 33.0
            payload = out.encode()
            s.put(opts.lowcmd_key, payload)
            stdout, _ = proc.communicate(timeout=8)
        line = next(ln for ln in stdout.splitlines() if ln.startswith("LOWCMD"))
        _, hexdata, kp7 = line.split()
        assert bytes.fromhex(hexdata) == payload and len(payload) == 812
        assert float(kp7) == 33.0
    finally:
        proc.kill()
        proc.wait()


# ---- Go2Hal ----------------------------------------------------------------------------------------------------------


def test_names_are_mapped_or_refused():
    assert list(sdk_index_map(ISAAC_NAMES)) == ISAAC_TO_SDK
    assert list(sdk_index_map(GO2_MOTOR_NAMES)) == list(range(12))
    with pytest.raises(HalError, match="no motor named.*FR_knee_joint"):
        Go2Hal([*GO2_MOTOR_NAMES[:11], "FR_knee_joint"])
    with pytest.raises(HalError, match="missing.*RL_calf_joint"):
        Go2Hal(GO2_MOTOR_NAMES[:11])
    with pytest.raises(HalError, match="duplicated.*FR_hip_joint"):
        Go2Hal([*GO2_MOTOR_NAMES, "FR_hip_joint"])


@pytest.mark.parametrize("prefix", [None, "go2"])
def test_open_fails_fast_naming_the_key(hal_factory, prefix):
    hal = hal_factory(free_port(), prefix=prefix, connect_timeout_s=1.0)
    t0 = time.monotonic()
    with pytest.raises(HalError) as e:
        hal.open()
    assert time.monotonic() - t0 < 4.0
    msg = str(e.value)
    key = "go2/rt/lowstate" if prefix else "rt/lowstate"
    assert f"'{key}'" in msg and "unilegs-emulate go2" in msg and "zenoh-bridge-dds" in msg
    assert ("--scope go2" in msg) == bool(prefix)
    assert hal.lifecycle is Lifecycle.UNCONFIGURED


def test_open_explains_rejected_frames(robot, hal_factory):
    robot.bad_only = True
    hal = hal_factory(robot.opts.port, connect_timeout_s=1.0)
    with pytest.raises(HalError, match="rejected.*bad_crc"):
        hal.open()


def test_read_maps_by_name_and_rejects_bad_frames(robot, hal_factory):
    hal = hal_factory(robot.opts.port)
    hal.open()
    assert hal.lifecycle is Lifecycle.INACTIVE
    s1 = hal.read()
    np.testing.assert_allclose(s1.q, 0.1 * np.array(ISAAC_TO_SDK), rtol=1e-6)  # FL_hip reads SDK slot 3
    np.testing.assert_array_equal(s1.quat, [1, 0, 0, 0])
    # foot_force is FR 100, FL 0, RR 100, RL 0; the description's feet are FL, FR, RL, RR
    assert list(s1.foot_contact) == [False, True, False, True]
    assert hal.remote.pressed("start") and hal.remote.velocity_command() == (0.5, -0.0, -0.0)
    assert wait_until(lambda: hal.read().seq > s1.seq)
    assert hal.read().timestamp > s1.timestamp
    good = robot.state.encode()
    robot.inject += [good[:-4], b"\x00\x00\x00\x00" + good[4:], good[:4] + b"\x00\x00" + good[6:],
                     good[:-1] + bytes([good[-1] ^ 1])]  # fmt: skip
    assert wait_until(lambda: all(hal.stats[k] >= 1 for k in ("bad_size", "bad_header", "bad_head", "bad_crc")))
    st = hal.stats
    assert (st["bad_size"], st["bad_header"], st["bad_head"], st["bad_crc"]) == (1, 1, 1, 1)
    assert "bad crc" in st["last_bad_frame"]
    np.testing.assert_allclose(hal.read().q, 0.1 * np.array(ISAAC_TO_SDK), rtol=1e-6)  # still the last good frame


def test_enable_refuses_when_someone_else_publishes_lowcmd(robot, hal_factory):
    hal = hal_factory(robot.opts.port)
    hal.open()
    stop = threading.Event()

    def intruder():  # e.g. the robot's sport service, routed to zenoh by the bridge
        while not stop.wait(0.01):
            robot.session.put(robot.opts.lowcmd_key, LowCmd.go2().encode())

    t = threading.Thread(target=intruder, daemon=True)
    t.start()
    try:
        with pytest.raises(HalError, match="another process is publishing rt/lowcmd.*close it first"):
            hal.enable()
        assert hal.lifecycle is Lifecycle.INACTIVE and hal.stats["foreign_lowcmd"] > 0
    finally:
        stop.set()
        t.join()
    time.sleep(0.25)  # the other one is gone: now it may enable
    hal.enable()
    assert hal.lifecycle is Lifecycle.ACTIVE


def test_enable_refuses_stale_state(robot, hal_factory):
    hal = hal_factory(robot.opts.port, state_timeout_s=0.1)
    hal.open()
    with pytest.raises(HalStateError):
        hal.write(cmd(np.zeros(12)))  # INACTIVE refuses commands
    robot.publishing = False
    time.sleep(0.2)
    with pytest.raises(HalError, match="stale"):
        hal.enable()
    assert robot.cmds == []  # nothing was ever published before enable


def test_commands_by_name_then_damping_only(robot, hal_factory):
    hal = hal_factory(robot.opts.port, damp_kd=4.0)
    hal.open()
    hal.enable()
    assert wait_until(lambda: len(robot.cmds) >= 3)
    first = robot.decoded_cmds()[0]  # between enable and the first write: damping
    assert np.all(first.kp == 0) and np.all(first.kd[:12] == 4.0)
    q = np.arange(12) * 0.1
    hal.write(cmd(q, kp=25.0, kd=0.7))
    assert wait_until(lambda: robot.decoded_cmds()[-1].kp[0] == 25.0)
    last = robot.decoded_cmds()[-1]
    np.testing.assert_allclose(last.q[ISAAC_TO_SDK], q, atol=1e-6)  # description joint i lands in its SDK slot
    assert list(last.mode) == [1] * 12 + [0] * 8 and np.all(last.kp[12:] == 0)
    n0 = len(robot.cmds)
    # the last target is republished without new writes (~500 Hz; the rate itself is a benchmark's, not a test's:
    # a fixed 0.2 s window counted 38 of 40 frames on a loaded 2-core CI machine)
    assert wait_until(lambda: len(robot.cmds) - n0 >= 40)
    assert all(c.kp[0] == 25.0 for c in robot.decoded_cmds()[n0:])

    hal.damp()
    assert hal.lifecycle is Lifecycle.DAMPING
    hal.write(cmd(q, kp=50.0))  # ignored while damping
    time.sleep(0.15)
    hal.close()
    frames = robot.decoded_cmds()
    first_damp = next(i for i, c in enumerate(frames) if i > 0 and frames[i - 1].kp[0] == 25.0 and c.kp[0] == 0)
    after = frames[first_damp:]
    assert len(after) >= 30  # damping kept being published until close
    assert all(np.all(c.kp == 0) and np.all(c.kd[:12] == 4.0) and np.all(c.q == 0) for c in after)
    assert not any(c.kp.max() > 0 for c in after)
    assert hal.stats["foreign_lowcmd"] == 0  # our own samples are never taken for someone else's
    assert hal.lifecycle is Lifecycle.FINALIZED
    hal.close()  # idempotent
    hal.damp()  # never raises


def test_watchdog_damps_when_state_stops(robot, hal_factory):
    # 0.3 s, not 0.1: a VM stall of ~120 ms during enable() tripped the freshness check before the test began
    hal = hal_factory(robot.opts.port, state_timeout_s=0.3, command_timeout_s=None)
    hal.open()
    hal.enable()
    hal.write(cmd(np.zeros(12), kp=30.0))
    robot.publishing = False
    assert wait_until(lambda: hal.lifecycle is Lifecycle.DAMPING, 2.0)
    assert any("stale" in f for f in hal.stats["faults"])
    assert wait_until(lambda: robot.decoded_cmds()[-1].kp.max() == 0)


def test_non_finite_command_damps(robot, hal_factory):
    hal = hal_factory(robot.opts.port)
    hal.open()
    hal.enable()
    bad = cmd(np.zeros(12))
    bad.q[3] = np.nan
    with pytest.raises(HalError, match="non-finite"):
        hal.write(bad)
    assert hal.lifecycle is Lifecycle.DAMPING


# ---- zenoh configuration ---------------------------------------------------------------------------------------------


def cfg(conf: zenoh.Config, key: str):
    return json.loads(conf.get_json(key))


def test_config_defaults_are_loopback_and_no_scouting(tmp_path):
    ctrl = build_config(ZenohOptions(port=7555))
    # the controller is a client (the robot side routes every other LowCmd publisher to it), the robot side a peer
    assert cfg(ctrl, "mode") == "client" and cfg(build_config(ZenohOptions(serve=True)), "mode") == "peer"
    assert cfg(ctrl, "connect/endpoints") == ["tcp/127.0.0.1:7555"] and cfg(ctrl, "listen/endpoints") == []
    assert cfg(ctrl, "scouting/multicast/enabled") is False and cfg(ctrl, "scouting/gossip/enabled") is False
    robot = build_config(ZenohOptions(port=7555, serve=True))
    assert cfg(robot, "listen/endpoints") == ["tcp/127.0.0.1:7555"] and cfg(robot, "connect/endpoints") == []
    assert ZenohOptions(prefix="go2").lowcmd_key == "go2/rt/lowcmd" and ZenohOptions().lowstate_key == "rt/lowstate"
    # A file: what it sets stays, explicit options win over it, defaults fill only what it leaves unset.
    f = tmp_path / "z.json5"
    f.write_text('{ listen: { endpoints: ["tcp/127.0.0.1:7666"] }, scouting: { gossip: { enabled: true } } }')
    c = build_config(ZenohOptions(config_file=f, port=7555, serve=True))
    assert cfg(c, "listen/endpoints") == ["tcp/127.0.0.1:7666"]
    assert cfg(c, "scouting/gossip/enabled") is True and cfg(c, "scouting/multicast/enabled") is False
    c = build_config(ZenohOptions(config_file=f, listen=("tcp/127.0.0.1:7777",), gossip=False))
    assert cfg(c, "listen/endpoints") == ["tcp/127.0.0.1:7777"] and cfg(c, "scouting/gossip/enabled") is False
    with pytest.raises(ValueError):
        build_config(ZenohOptions(mode="router"))  # type: ignore[arg-type]


def test_acl_config_denies_lowcmd_puts(tmp_path):
    acl = tmp_path / "acl.json5"
    acl.write_text(
        """{ access_control: { enabled: true, default_permission: "allow",
               rules: [ { id: "no_lowcmd", messages: ["put"], flows: ["ingress"], permission: "deny",
                          key_exprs: ["rt/lowcmd"] } ],
               subjects: [ { id: "anyone" } ],
               policies: [ { rules: ["no_lowcmd"], subjects: ["anyone"] } ] } }"""
    )
    port = free_port()
    got: list[tuple[str, bytes]] = []
    with (
        open_session(ZenohOptions(serve=True, port=port, config_file=acl)) as guarded,
        open_session(ZenohOptions(port=port)) as sender,
    ):
        guarded.declare_subscriber("rt/**", lambda s: got.append((str(s.key_expr), s.payload.to_bytes())))
        assert wait_until(lambda: (sender.put("rt/lowstate", b"probe"), got)[1], 3.0)  # the link is up
        for _ in range(10):
            sender.put("rt/lowcmd", LowCmd.go2().encode())
            sender.put("rt/lowstate", b"allowed")
            time.sleep(0.01)
        assert wait_until(lambda: got.count(("rt/lowstate", b"allowed")) == 10, 2.0)  # the link works ...
        time.sleep(0.1)
        assert [k for k, _ in got if k == "rt/lowcmd"] == []  # ... and the ACL dropped every lowcmd put


def test_tls_link_with_a_self_signed_certificate(tmp_path):
    pytest.importorskip("cryptography")
    import datetime
    import ipaddress

    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    now = datetime.datetime.now(datetime.UTC)

    def cert(subject, issuer, pub, sign_key, ca: bool, san=None):
        b = (x509.CertificateBuilder().subject_name(subject).issuer_name(issuer).public_key(pub)
             .serial_number(x509.random_serial_number()).not_valid_before(now - datetime.timedelta(minutes=5))
             .not_valid_after(now + datetime.timedelta(hours=1))
             .add_extension(x509.BasicConstraints(ca=ca, path_length=None), critical=True))  # fmt: skip
        if san:
            b = b.add_extension(x509.SubjectAlternativeName(san), critical=False)
        return b.sign(sign_key, hashes.SHA256())

    name = lambda cn: x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])  # noqa: E731
    ca_key, key = ec.generate_private_key(ec.SECP256R1()), ec.generate_private_key(ec.SECP256R1())
    ca = cert(name("unilegs test ca"), name("unilegs test ca"), ca_key.public_key(), ca_key, True)
    loopback_san = [x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]
    srv = cert(name("robot"), ca.subject, key.public_key(), ca_key, False, loopback_san)
    pem = serialization.Encoding.PEM
    (tmp_path / "ca.pem").write_bytes(ca.public_bytes(pem))
    (tmp_path / "srv.pem").write_bytes(srv.public_bytes(pem))
    (tmp_path / "srv.key").write_bytes(
        key.private_bytes(pem, serialization.PrivateFormat.PKCS8, serialization.NoEncryption())
    )
    tls = lambda d: json.dumps({"transport": {"link": {"tls": d}}})  # noqa: E731
    (tmp_path / "srv.json5").write_text(
        tls({"listen_certificate": str(tmp_path / "srv.pem"), "listen_private_key": str(tmp_path / "srv.key")})
    )
    (tmp_path / "cli.json5").write_text(tls({"root_ca_certificate": str(tmp_path / "ca.pem")}))
    ep = f"tls/127.0.0.1:{free_port()}"
    got: list[bytes] = []
    with open_session(ZenohOptions(serve=True, listen=(ep,), config_file=tmp_path / "srv.json5")) as robot_side:
        robot_side.declare_subscriber("rt/lowcmd", lambda s: got.append(s.payload.to_bytes()))
        with pytest.raises(ConnectionError, match="tls/127.0.0.1"):  # no CA: the certificate is not trusted
            open_session(ZenohOptions(mode="client", connect=(ep,)))
        with open_session(ZenohOptions(mode="client", connect=(ep,), config_file=tmp_path / "cli.json5")) as ctrl:
            payload = LowCmd.go2().encode()
            assert wait_until(lambda: (ctrl.put("rt/lowcmd", payload), got)[1], 3.0)
    assert got[0] == payload
