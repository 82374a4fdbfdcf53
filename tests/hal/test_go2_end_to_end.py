"""``unilegs-run --hal go2`` against ``unilegs-emulate go2`` running in another process, over zenoh on loopback.

* stand, walk, L2+B: the emulator's scripted wireless remote drives PASSIVE -> STAND -> WALK -> DAMP; the walk uses a
  real exported ONNX policy (an ``MLPTeacherPolicy`` whose last layer outputs ``initial_action``: it holds the default
  pose, so this proves the WALK path end to end, not gait quality); the emulator's JSON reports show the trunk up
  while standing and walking and no stiff LowCmd after the damping began;
* an emulator fault injected from its command line (``--fault freeze@T``) ends the run in DAMP, exit code 4;
* another publisher on ``rt/lowcmd``: the run is refused before any command reaches the robot;
* no robot at all: the run fails within seconds, naming the key it waited for and how to start the emulator;
* the TLS and access-control configs documented in hal/README.md work as written.

Timing assertions are in events and counters, never tight wall-clock bounds (this VM stalls 40-120 ms at p99); the
runtime's watchdogs are set generously (``--stale-ms 500 --overrun-ms 500``) where a test is not about them.
"""

from __future__ import annotations

import json
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import torch
import zenoh

from unilegs.contract import ObservationLayout, initial_action
from unilegs.export.onnx_io import export_policy
from unilegs.hal.base import HalError, JointCommand
from unilegs.hal.go2.backend import Go2Hal
from unilegs.hal.go2.emulate_cli import parse_fault
from unilegs.hal.go2.emulator import Go2Emulator, RemoteScript
from unilegs.hal.go2.messages import LowCmd
from unilegs.hal.go2.transport import ZenohOptions, loopback, open_session
from unilegs.runtime import cli
from unilegs.training.students import MLPTeacherPolicy

zenoh.init_log_from_env_or("error")

LYING_M = 0.06  # trunk height of the emulated Go2 lying on the floor (measured: 0.057 m)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Emulator:
    """``unilegs-emulate go2`` in a subprocess; stdout lines are collected by a thread (the pipe never fills)."""

    def __init__(self, port: int, *args: str) -> None:
        self.port = port
        cmd = [
            sys.executable,
            "-m",
            "unilegs.hal.go2.emulate_cli",
            "go2",
            "--port",
            str(port),
            "--report-every",
            "0.25",
            "--cmd-timeout-ms",
            "1000",
            *args,
        ]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        end = time.monotonic() + 60
        while not any(ln.startswith("unilegs-emulate: Go2") for ln in self.lines):
            if self.proc.poll() is not None or time.monotonic() > end:
                self.stop()
                raise RuntimeError(f"the emulator did not start: {self.proc.stderr.read()}")
            time.sleep(0.02)

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line.rstrip("\n"))

    def stop(self) -> int:
        """SIGTERM, wait, return the exit code (the emulator prints its final report on the way out)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            rc = self.proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            rc = self.proc.wait()
        self._reader.join(timeout=5)
        return rc

    @property
    def reports(self) -> list[dict]:
        return [json.loads(ln) for ln in self.lines if ln.startswith("{")]


@pytest.fixture(scope="module")
def hold_policy(tmp_path_factory, go2_desc):
    """A real exported ONNX policy that always outputs the action holding the default pose."""
    torch.manual_seed(0)
    net = MLPTeacherPolicy(ObservationLayout(go2_desc.num_joints).size, go2_desc.num_joints, (16,))
    with torch.no_grad():
        net.net[-1].weight.zero_()
        net.net[-1].bias.copy_(torch.as_tensor(initial_action(go2_desc), dtype=torch.float32))
    path = tmp_path_factory.mktemp("policy") / "hold_go2.onnx"
    export_policy(net, go2_desc, path)
    return path


@pytest.fixture(scope="module")
def go2_desc():
    from unilegs.robot import load_robot

    return load_robot("go2")


def transitions(out: str) -> list[tuple[str, str]]:
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("transitions"))
    return re.findall(r"(\w+)->(\w+) @", line)


def faults_line(out: str) -> str:
    return next(ln for ln in out.splitlines() if ln.strip().startswith("faults"))


# Emulator seconds: L2+A held 2.5-4 s (the runtime is up well before: a chord already held when it starts does not
# fire), stand ramp 2 s, Start at 6 s, L2+B at 8 s.
REMOTE = "2.5:L2+A,4:,6:start,6.5:,8:L2+B,9:"
L2B_AT = 8.0


def test_stand_walk_and_damp_from_the_remote(hold_policy, go2_desc, capsys):
    port = free_port()
    emu = Emulator(port, "--remote", REMOTE)
    try:
        rc = cli.main(
            [
                "--hal",
                "go2",
                "--port",
                str(port),
                "--policy",
                str(hold_policy),
                "--duration",
                "9",
                "--stale-ms",
                "500",
                "--overrun-ms",
                "500",
            ]
        )
    finally:
        emu_rc = emu.stop()
    out = capsys.readouterr().out
    assert rc == cli.EXIT_OK, out
    assert emu_rc == 0
    assert transitions(out) == [("PASSIVE", "STAND"), ("STAND", "WALK"), ("WALK", "DAMP")], out
    assert "operator: damp requested" in faults_line(out), out  # DAMP came from L2+B, not from the end of the run

    reports = emu.reports
    final = reports[-1]
    assert final.get("final") is True
    st = final["stats"]
    # Gains tell the modes apart on the robot side: stand controller kp 60, the policy's kp 20, damping kp 0.
    stand = [r for r in reports if r["kp_max"] == go2_desc.stand_kp]
    walk = [r for r in reports if r["kp_max"] == go2_desc.kp]
    assert len(stand) >= 8 and len(walk) >= 4, [(r["t"], r["kp_max"]) for r in reports]
    assert max(r["base_height"] for r in stand) > 0.8 * go2_desc.base_height  # stood up (0.31 m nominal)
    assert min(r["base_height"] for r in walk) > LYING_M + 0.09, [r["base_height"] for r in walk]  # still up
    assert walk[0]["t"] > stand[-1]["t"] - 0.3  # walk followed the stand
    # Damping reached the robot after L2+B was pressed (and promptly), nothing stiff after it, every frame valid.
    assert L2B_AT <= st["first_damp_t"] < L2B_AT + 1.0, st
    assert st["lowcmd_kp_after_damp"] == 0, st
    assert st["lowcmd_rejected"] == 0 and st["lowcmd_bad_level"] == 0, st
    assert st["lowcmd_kp"] > 1000  # ~5 s of stiff commands republished at ~500 Hz
    after = [r for r in reports if r["t"] > st["first_damp_t"] + 0.1 and not r.get("final")]
    assert after and all(r["kp_max"] == 0 for r in after)


def test_an_emulator_fault_from_the_command_line_ends_in_damp(go2_desc, capsys):
    port = free_port()
    emu = Emulator(port, "--remote", "2.5:L2+A,4:", "--fault", "freeze@4.5")  # freeze during the stand ramp
    try:
        rc = cli.main(
            [
                "--hal",
                "go2",
                "--port",
                str(port),
                "--no-policy",
                "--duration",
                "5.5",
                "--stale-ms",
                "300",
                "--overrun-ms",
                "500",
            ]
        )
    finally:
        emu.stop()
    out = capsys.readouterr().out
    assert rc == cli.EXIT_FAULT, out
    assert transitions(out) == [("PASSIVE", "STAND"), ("STAND", "DAMP")], out
    # the loop's stale watchdog or the HAL's own (same limit) names it: whichever fires first
    line = faults_line(out)
    assert "stale_state" in line or ("hal_damped" in line and "stale" in line), out
    assert any("fault freeze=True" in ln for ln in emu.lines)
    st = emu.reports[-1]["stats"]
    assert st["first_damp_t"] is not None and st["first_damp_t"] >= 4.5, st
    assert st["lowcmd_kp"] > 0 and st["lowcmd_kp_after_damp"] == 0, st


def test_another_lowcmd_publisher_is_refused_before_any_command(capsys):
    port = free_port()
    emu = Emulator(port)
    stop = threading.Event()
    # A second controller started before us (in this test a second zenoh session), connected to the robot side as a
    # zenoh peer like any other: the robot side routes its LowCmd to our client session, so enable() sees it.
    intruder = open_session(ZenohOptions(mode="peer", port=port))
    pub = intruder.declare_publisher("rt/lowcmd")

    def publish() -> None:
        while not stop.wait(0.01):
            pub.put(LowCmd.go2().encode())

    t = threading.Thread(target=publish, daemon=True)
    t.start()
    try:
        rc = cli.main(["--hal", "go2", "--connect", loopback(port), "--no-policy", "--duration", "3"])
    finally:
        stop.set()
        t.join()
        intruder.close()
        emu.stop()
    err = capsys.readouterr().err
    assert rc == cli.EXIT_REFUSED, err
    assert "another process is publishing rt/lowcmd" in err and "close it first" in err
    st = emu.reports[-1]["stats"]
    # the robot was there, heard the intruder (untagged) and nothing from us (our samples carry a session tag)
    assert st["lowstate_sent"] > 0 and set(st["lowcmd_sources"]) == {"untagged"}, st


def test_no_robot_fails_fast_naming_the_key_and_the_emulator():
    port = free_port()  # nothing listens there
    t0 = time.monotonic()
    p = subprocess.run(
        [sys.executable, "-m", "unilegs.runtime.cli", "--hal", "go2", "--port", str(port), "--no-policy"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    elapsed = time.monotonic() - t0
    assert p.returncode == cli.EXIT_REFUSED, (p.stdout, p.stderr)
    assert elapsed < 10.0  # 3 s connect timeout + interpreter start-up
    assert "'rt/lowstate'" in p.stderr and "unilegs-emulate go2" in p.stderr and "zenoh-bridge-dds" in p.stderr
    assert f"tcp/127.0.0.1:{port}" in p.stderr


def test_fault_and_remote_script_parsing():
    assert parse_fault("drop=0.5@2") == (2.0, "drop", 0.5)
    assert parse_fault("delay=300@1.5") == (1.5, "delay_s", 0.3)
    assert parse_fault("freeze@4") == (4.0, "freeze", True) and parse_fault("nan") == (0.0, "nan", True)
    with pytest.raises(ValueError, match="unknown fault"):
        parse_fault("explode@1")
    script = RemoteScript.parse("1:L2+A,3:,5:start+ly=0.5")
    assert script.at(0.5).keys == 0
    assert script.at(1.0).pressed("L2") and script.at(2.9).pressed("A") and script.at(3.0).keys == 0
    assert script.at(9.0).pressed("start") and np.isclose(script.at(9.0).ly, 0.5)


@pytest.mark.parametrize(
    ("text", "why"),
    [
        ("1:foo", "unknown key 'foo'"),
        ("1:zz=0.5", "unknown stick 'zz'"),
        ("1:ly=nan", "stick ly must be a finite number in [-1, 1]"),
        ("1:ly=5", "stick ly must be a finite number in [-1, 1]"),
        ("nan:L2+A", "the time must be a finite number >= 0"),
        ("-5:A", "the time must be a finite number >= 0"),
        ("garbage", "--remote 'garbage': the time"),
    ],
)
def test_bad_remote_script_is_one_line(text, why):
    """A script the emulator cannot play is refused naming the item, not a KeyError or a NaN stick on the wire."""
    with pytest.raises(ValueError, match=re.escape(why)):
        RemoteScript.parse(text)


# ---- the robot-network configs of hal/README.md ----------------------------------------------------------------------

README = Path(__file__).resolve().parents[2] / "hal" / "README.md"


def readme_configs() -> dict[str, str]:
    """The ```json5 blocks of hal/README.md whose first line is ``// <name>.json5``."""
    return {
        m.group(1): m.group(0)[len("```json5") : -3]
        for m in re.finditer(r"```json5\n// (\S+\.json5)\n.*?```", README.read_text(), re.S)
    }


def make_certs(d: Path) -> None:
    """What the README's openssl lines make: a CA, the robot (SAN 127.0.0.1 here), a controller and a viewer."""
    import datetime
    import ipaddress

    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    now = datetime.datetime.now(datetime.UTC)
    name = lambda cn: x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])  # noqa: E731
    pem = serialization.Encoding.PEM

    def cert(cn, key, issuer, sign_key, ca=False, san=None, usage=None):
        b = (x509.CertificateBuilder().subject_name(name(cn)).issuer_name(issuer).public_key(key.public_key())
             .serial_number(x509.random_serial_number()).not_valid_before(now - datetime.timedelta(minutes=5))
             .not_valid_after(now + datetime.timedelta(hours=1))
             .add_extension(x509.BasicConstraints(ca=ca, path_length=None), critical=True))  # fmt: skip
        if san:
            b = b.add_extension(x509.SubjectAlternativeName(san), critical=False)
        if usage:
            b = b.add_extension(x509.ExtendedKeyUsage([usage]), critical=False)
        return b.sign(sign_key, hashes.SHA256())

    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca = cert("unilegs-ca", ca_key, name("unilegs-ca"), ca_key, ca=True)
    (d / "ca.pem").write_bytes(ca.public_bytes(pem))
    for file, cn, san, usage in (
        ("robot", "go2-robot", [x509.IPAddress(ipaddress.ip_address("127.0.0.1"))], ExtendedKeyUsageOID.SERVER_AUTH),
        ("controller", "unilegs-controller", None, ExtendedKeyUsageOID.CLIENT_AUTH),
        ("viewer", "viewer", None, ExtendedKeyUsageOID.CLIENT_AUTH),
    ):
        key = ec.generate_private_key(ec.SECP256R1())
        (d / f"{file}.pem").write_bytes(cert(cn, key, ca.subject, ca_key, san=san, usage=usage).public_bytes(pem))
        (d / f"{file}.key").write_bytes(
            key.private_bytes(pem, serialization.PrivateFormat.PKCS8, serialization.NoEncryption())
        )


def stiff(desc, kp: float = 20.0) -> JointCommand:
    n = desc.num_joints
    z = np.zeros(n)
    return JointCommand(q=desc.default_pose.copy(), dq=z, kp=np.full(n, kp), kd=np.full(n, 0.5), tau_ff=z.copy())


def test_documented_robot_network_configs(tmp_path, go2_desc):
    pytest.importorskip("cryptography")
    files = readme_configs()
    assert set(files) == {"robot-tls.json5", "controller-tls.json5", "robot-acl.json5", "controller-mtls.json5"}
    make_certs(tmp_path)
    for fname, text in files.items():  # as documented, certificates from the temporary folder
        (tmp_path / fname).write_text(text.replace("/etc/unilegs/tls/", f"{tmp_path}/"))
    (tmp_path / "viewer-mtls.json5").write_text(
        (tmp_path / "controller-mtls.json5").read_text().replace("controller.", "viewer.")
    )
    names = list(go2_desc.joint_names)

    def robot(config: str, ep: str) -> Go2Emulator:  # the listen address explicit: it wins over the file's
        emu = Go2Emulator(go2_desc, options=ZenohOptions(listen=(ep,), prefix="go2", config_file=tmp_path / config))
        emu.start()
        return emu

    def controller(config: str, ep: str, **kw) -> Go2Hal:  # generous watchdogs: this test is about the link
        kw = {"state_timeout_s": 1.0, "command_timeout_s": None, **kw}
        return Go2Hal(names, ZenohOptions(connect=(ep,), prefix="go2", config_file=tmp_path / config), **kw)

    # TLS: the controller reads the robot's state over an authenticated, encrypted link.
    ep = f"tls/127.0.0.1:{free_port()}"
    emu = robot("robot-tls.json5", ep)
    hal = controller("controller-tls.json5", ep)
    try:
        hal.open()
        assert hal.read() is not None and hal.stats["frames"] > 0
    finally:
        hal.close()
        emu.stop()

    # Mutual TLS + access control.
    ep = f"tls/127.0.0.1:{free_port()}"
    emu = robot("robot-acl.json5", ep)
    hal = controller("controller-mtls.json5", ep)
    stop = threading.Event()
    try:
        hal.open()

        # The owner check still works through the ACL: a LowCmd published on the robot side reaches us.
        def sport_mode() -> None:  # e.g. the robot's sport service, routed by the bridge
            while not stop.wait(0.01):
                emu._session.put("go2/rt/lowcmd", LowCmd.go2().encode())

        sport = threading.Thread(target=sport_mode, daemon=True)
        sport.start()
        with pytest.raises(HalError, match="another process is publishing go2/rt/lowcmd"):
            hal.enable()
        stop.set()
        sport.join()
        time.sleep(0.5)
        hal.enable()  # the controller commands the robot
        for _ in range(10):
            hal.write(stiff(go2_desc))
            time.sleep(0.02)
        assert emu.stats["lowcmd_kp"] > 0
        hal.damp()
        time.sleep(0.1)
        # A viewer receives LowState, but its stiff commands never reach the robot.
        got: list[int] = []
        with open_session(ZenohOptions(connect=(ep,), config_file=tmp_path / "viewer-mtls.json5")) as viewer:
            viewer.declare_subscriber("go2/rt/lowstate", lambda smp: got.append(1))
            bad = LowCmd.go2()
            bad.kp[:12] = 99.0
            end = time.monotonic() + 0.5
            while time.monotonic() < end:
                viewer.put("go2/rt/lowcmd", bad.encode())
                time.sleep(0.01)
        assert len(got) > 20
        assert emu.stats["lowcmd_kp_after_damp"] == 0 and emu.stats["last_kp_max"] == 0.0, emu.stats
        # Without a client certificate there is no link, hence no state.
        with pytest.raises(HalError, match="no valid LowState"):
            controller("controller-tls.json5", ep, connect_timeout_s=1.0).open()
    finally:
        stop.set()
        hal.close()
        emu.stop()
