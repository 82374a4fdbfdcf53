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
from typing import Literal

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
        mode: "peer" (default; talks directly to the bridge) or "client" (through a zenoh router).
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

    mode: Literal["peer", "client"] = "peer"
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

    def describe(self) -> str:
        """Where this session will go, for error messages."""
        conf = build_config(self)
        return f"mode {self.mode}, connect {_get(conf, 'connect/endpoints')}, listen {_get(conf, 'listen/endpoints')}"


def _get(conf: zenoh.Config, key: str) -> object:
    return json.loads(conf.get_json(key))


def build_config(opts: ZenohOptions) -> zenoh.Config:
    """A ``zenoh.Config`` from the file (if any), the explicit options over it, then the safe defaults."""
    if opts.mode not in ("peer", "client"):
        raise ValueError(f"zenoh mode must be 'peer' or 'client', got {opts.mode!r}")
    conf = zenoh.Config.from_file(str(opts.config_file)) if opts.config_file else zenoh.Config()
    pristine = zenoh.Config()

    def unset(key: str) -> bool:
        return _get(conf, key) == _get(pristine, key)

    def put(key: str, value: object, explicit: bool) -> None:
        if explicit or unset(key):
            conf.insert_json5(key, json.dumps(value))

    put("mode", opts.mode, True)
    default_connect = [] if opts.serve else [loopback(opts.port)]
    default_listen = [loopback(opts.port)] if opts.serve else []
    if opts.mode == "client":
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


def open_session(opts: ZenohOptions) -> zenoh.Session:
    """Open a zenoh session for ``opts``; zenoh errors become ``ConnectionError`` naming the endpoints."""
    conf = build_config(opts)
    try:
        return zenoh.open(conf)
    except Exception as e:  # zenoh.ZError and pyo3 panics alike
        raise ConnectionError(f"cannot open a zenoh session ({opts.describe()}): {e}") from e
