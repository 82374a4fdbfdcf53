"""Zenoh session options for the Go2 link (zenoh-bridge-dds on the robot, or ``unilegs-emulate go2`` locally).

Why explicit: zenoh's defaults are made for discovery, not for a robot. A default peer listens on every interface
(``tcp/[::]:0``) and scouts by UDP multicast, so two unrelated processes on a network find each other and a stray
``rt/lowcmd`` publisher can reach a robot. Here nothing is discovered: the controller connects to, and the robot side
listens on, ``tcp/127.0.0.1:<port>`` unless told otherwise; multicast scouting and gossip are off unless asked.

A zenoh JSON5 file (TLS certificates, access control, anything else) can be given; it is loaded first, then every
option passed explicitly is applied over it, and the loopback/no-scouting defaults are applied only to keys the file
leaves at zenoh's own default. So a file that sets ``listen/endpoints`` keeps them, one that does not still listens on
loopback only.

The bridge maps DDS topic ``rt/lowstate`` to key ``rt/lowstate``, or ``<scope>/rt/lowstate`` when started with
``--scope <scope>``; ``prefix`` is that scope.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import zenoh

LOWSTATE_KEY = "rt/lowstate"
LOWCMD_KEY = "rt/lowcmd"
DEFAULT_PORT = 7447


def loopback(port: int) -> str:
    """The loopback TCP endpoint ``tcp/127.0.0.1:<port>``."""
    return f"tcp/127.0.0.1:{int(port)}"


@dataclass(frozen=True)
class ZenohOptions:
    """How to reach the robot (or emulator) over zenoh.

    Attributes:
        mode: "client" or "peer"; None (default) = "client" for the controller, "peer" for the side that serves.
            Why client: a zenoh peer does not forward between two other peers, so with a controller in peer mode a
            second controller connected to the same bridge (peer mode, gossip off) is invisible to our LowCmd monitor;
            the bridge (or emulator) routes for its clients, so a client sees every other publisher of ``rt/lowcmd``
            reaching the robot, which is what the owner check and the second-commander watchdog need.
        connect: endpoints to connect to; None = ``tcp/127.0.0.1:<port>`` for the controller side, none for the
            robot side (``serve=True``).
        listen: endpoints to listen on; None = ``tcp/127.0.0.1:<port>`` for the robot side, none for the controller.
        port: the loopback port the defaults use.
        serve: True for the side that listens (robot emulator, fake robot in tests), False for the controller.
        prefix: the bridge's ``--scope``; keys become ``<prefix>/rt/lowstate``.
        config_file: a zenoh JSON5 config loaded first (TLS, access control, ...).
        multicast_scouting: None = off unless the file turns it on.
        gossip: None = off unless the file turns it on.
    """

    mode: Literal["peer", "client"] | None = None
    connect: tuple[str, ...] | None = None
    listen: tuple[str, ...] | None = None
    port: int = DEFAULT_PORT
    serve: bool = False
    prefix: str | None = None
    config_file: str | Path | None = None
    multicast_scouting: bool | None = None
    gossip: bool | None = None

    def key(self, name: str) -> str:
        """The zenoh key for a DDS topic name, e.g. ``key("rt/lowcmd")`` -> ``go2/rt/lowcmd`` with prefix "go2"."""
        prefix = (self.prefix or "").strip("/")
        return f"{prefix}/{name}" if prefix else name

    @property
    def lowstate_key(self) -> str:
        return self.key(LOWSTATE_KEY)

    @property
    def lowcmd_key(self) -> str:
        return self.key(LOWCMD_KEY)

    @property
    def effective_mode(self) -> str:
        return self.mode or ("peer" if self.serve else "client")

    def describe(self) -> str:
        """Where this session will go, for error messages."""
        conf = build_config(self)
        return (
            f"mode {self.effective_mode}, connect {_get(conf, 'connect/endpoints')}, "
            f"listen {_get(conf, 'listen/endpoints')}"
        )


def _get(conf: zenoh.Config, key: str) -> Any:  # JSON: whatever the key holds
    return json.loads(conf.get_json(key))


def build_config(opts: ZenohOptions) -> zenoh.Config:
    """A ``zenoh.Config`` from the file (if any), the explicit options over it, then the safe defaults."""
    mode = opts.effective_mode
    if mode not in ("peer", "client"):
        raise ValueError(f"zenoh mode must be 'peer' or 'client', got {opts.mode!r}")
    conf = _load_file(opts.config_file) if opts.config_file else zenoh.Config()
    pristine = zenoh.Config()

    def unset(key: str) -> bool:
        return _get(conf, key) == _get(pristine, key)

    def put(key: str, value: object, explicit: bool) -> None:
        if explicit or unset(key):
            try:
                conf.insert_json5(key, json.dumps(value))
            except zenoh.ZError as e:  # e.g. an endpoint that is not <protocol>/<address>: a usage error
                why = (
                    "each must be <protocol>/<address>, e.g. tcp/192.168.123.161:7447"
                    if key.endswith("endpoints")
                    else (str(e).splitlines() or ["refused by zenoh"])[0]
                )
                raise ValueError(f"zenoh {key} {value!r}: {why}") from None

    put("mode", mode, True)
    default_connect = [] if opts.serve else [loopback(opts.port)]
    default_listen = [loopback(opts.port)] if opts.serve else []
    if mode == "client":
        default_listen = []
    connect, listen = opts.connect, opts.listen
    put("connect/endpoints", list(connect) if connect is not None else default_connect, connect is not None)
    put("listen/endpoints", list(listen) if listen is not None else default_listen, listen is not None)
    put("scouting/multicast/enabled", bool(opts.multicast_scouting), opts.multicast_scouting is not None)
    put("scouting/gossip/enabled", bool(opts.gossip), opts.gossip is not None)
    # A peer retries a connect endpoint that is not up yet in the background; retry every 0.5 s, not up to 4 s,
    # so a controller started before the emulator connects promptly.
    put("connect/retry", {"period_init_ms": 250, "period_max_ms": 500, "period_increase_factor": 1.5}, False)
    return conf


def _load_file(path: str | Path) -> zenoh.Config:
    """A zenoh JSON5 file; a missing or malformed one is a ``ValueError`` with one line (zenoh's text spans several,
    with a source location)."""
    try:
        return zenoh.Config.from_file(str(path))
    except Exception as e:  # zenoh.ZError
        lines = [ln.strip(" |=^-") for ln in str(e).splitlines()]
        detail = " ".join(ln.split(" at /")[0] for ln in lines if ln.strip())
        raise ValueError(f"--zenoh-config {path}: not a usable zenoh config ({detail})") from None


def open_session(opts: ZenohOptions, retry_s: float = 5.0) -> zenoh.Session:
    """Open a zenoh session for ``opts``; zenoh errors become ``ConnectionError`` naming the endpoints.

    A peer keeps retrying its connect endpoints in the background by itself; a client fails at once while the other
    side is not up yet, so a client is retried here for up to ``retry_s`` (a controller started just before the
    emulator or the bridge still connects)."""
    import time

    conf = build_config(opts)
    deadline = time.monotonic() + retry_s
    while True:
        try:
            return zenoh.open(conf)
        except Exception as e:  # zenoh.ZError and pyo3 panics alike
            if opts.effective_mode != "client" or time.monotonic() >= deadline:
                raise ConnectionError(f"cannot open a zenoh session ({opts.describe()}): {e}") from e
        time.sleep(0.25)
        conf = build_config(opts)  # zenoh.open consumes the config


_LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "[::1]", "::1")


def link_warning(opts: ZenohOptions) -> str | None:
    """Why this link may let a second commander reach the robot, or None when it is loopback only or mutual TLS
    (the only zenoh setup under which the robot's access control can tell our controller from anyone else)."""
    conf = build_config(opts)
    endpoints = [str(e) for e in (_get(conf, "connect/endpoints") or []) + (_get(conf, "listen/endpoints") or [])]
    remote = [e for e in endpoints if _host(e) not in _LOOPBACK_HOSTS]
    if not remote:
        return None
    tls = _get(conf, "transport/link/tls") or {}
    mtls = bool(tls.get("enable_mtls")) and bool(
        tls.get("connect_certificate") or tls.get("connect_certificate_base64")
    )
    if mtls and all(e.startswith(("tls/", "quic/")) for e in remote):
        return None
    return (
        f"the zenoh link {', '.join(remote)} is neither loopback nor mutual TLS: anyone who can reach it can "
        "publish rt/lowcmd to the robot (we detect a second commander only when its samples reach us). Use mutual "
        "TLS with access control on the robot (hal/README.md, 'Secure defaults')"
    )


def _host(endpoint: str) -> str:
    """``tcp/192.168.123.18:7447#iface=eth0`` -> ``192.168.123.18``."""
    addr = endpoint.split("/", 1)[-1].split("#", 1)[0].split("?", 1)[0]
    return addr.rsplit(":", 1)[0] if addr.count(":") == 1 or addr.startswith("[") else addr
