"""Zenoh configuration that keeps traffic on this machine unless told otherwise (DESIGN.md section 5)."""

from __future__ import annotations

import argparse
import json
import logging
import random
import socket
from collections.abc import Sequence
from pathlib import Path

import zenoh

_LOGGER = logging.getLogger(__name__)

MODES = ("peer", "router", "client")
"""Zenoh session modes we accept."""

DEFAULT_KEY_ROOT = "showme"
"""Key root unless --key-root says otherwise (agent.bus.keys.Keys)."""

SERVICE_ENDPOINT = "tcp/127.0.0.1:7447"
"""Where `showme run` listens unless told otherwise, and where clients look for it (zenoh's conventional port)."""


class ConfigError(ValueError):
    """A zenoh option that cannot be used, with the reason."""


def endpoints(conf: zenoh.Config, which: str = "listen") -> list[str]:
    """The `listen` or `connect` endpoints of a zenoh.Config (a per-mode map is read for the config's mode)."""
    found = json.loads(conf.get_json(f"{which}/endpoints")) or []
    if isinstance(found, dict):  # {"router": [...], "peer": [...], "client": [...]}
        found = found.get(json.loads(conf.get_json("mode")) or "peer", [])
    return list(found)


EPHEMERAL_FILE = Path("/proc/sys/net/ipv4/ip_local_port_range")
"""Linux's range of ports it picks itself (outgoing connections, binds to port 0)."""


def _ephemeral_range() -> tuple[int, int]:
    try:
        lo, hi = (int(v) for v in EPHEMERAL_FILE.read_text().split())
        return lo, hi
    except (OSError, ValueError):
        return 49152, 65535  # IANA's dynamic range: other systems' default


def free_port() -> int:
    """A TCP port on 127.0.0.1 that is free now, for a listener that binds it a moment later
    (a child process told to `--listen` on it, a profile's endpoint).

    The port is not the kernel's to give: it is drawn at random below the ephemeral range, where
    no outgoing connection's source port and no bind to port 0 of any process can take it between
    this choice and the caller's bind (a port-0 pick is exactly what the next connect() may get).
    Only another free_port() could draw the same port meanwhile (about 1 in 20,000); a caller that
    can, retries on "Address already in use". Where the caller binds the socket itself, bind port 0
    and read it back instead."""
    lo, _ = _ephemeral_range()
    pool = range(10000, lo) if lo > 12000 else range(0)
    rng = random.SystemRandom()
    for _ in range(64 if pool else 0):
        port = rng.choice(pool)
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
            try:
                sock.bind(("127.0.0.1", port))
            except OSError:
                continue  # in use: draw again
            return port
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:  # no room below the range
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _check_endpoints(what: str, endpoints: Sequence[str]) -> list[str]:
    out = []
    for ep in endpoints:
        if not isinstance(ep, str) or "/" not in ep:
            raise ConfigError(f"{what} endpoint must look like tcp/127.0.0.1:7447, got {ep!r}")
        out.append(ep)
    return out


def loopback_config(
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    mode: str = "peer",
    config_file: str | Path | None = None,
) -> zenoh.Config:
    """A zenoh.Config with multicast and gossip scouting off and explicit endpoints.

    With neither `listen` nor `connect`, the session listens on tcp/127.0.0.1 with a
    free port (never 0.0.0.0). A JSON5 `config_file` is read first; our safety
    overrides (scouting off) and the given endpoints are applied over it, so a host
    file can tune transports but cannot turn discovery on behind our back.
    """
    if mode not in MODES:
        raise ConfigError(f"zenoh mode must be one of {', '.join(MODES)}, got {mode!r}")
    listen = _check_endpoints("listen", listen)
    connect = _check_endpoints("connect", connect)
    if config_file is not None:
        try:
            conf = zenoh.Config.from_file(str(config_file))
        except Exception as err:  # zenoh raises ZError for a missing or malformed file
            raise ConfigError(f"{config_file}: not a usable zenoh config file: {err}") from err
    else:
        conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    if not listen and not connect and config_file is None:
        listen = [f"tcp/127.0.0.1:{free_port()}"]
    if listen:
        conf.insert_json5("listen/endpoints", json.dumps(listen))
    elif config_file is None:
        # zenoh's own default listens on every interface; a pure client needs none.
        conf.insert_json5("listen/endpoints", "[]")
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps(connect))
    return conf


def add_zenoh_options(parser: argparse.ArgumentParser, *, default_listen: str | None = None) -> None:
    """Add --connect, --listen, --config, --key-root and --mode (after zenoh's examples/common/common.py).

    `default_listen`: where the command listens when given no endpoint and no config file (the
    service: SERVICE_ENDPOINT); otherwise tcp/127.0.0.1 on a free port."""
    group = parser.add_argument_group("zenoh")
    group.add_argument("--connect", metavar="ENDPOINT", action="append", default=[],
                       help=f"endpoint to connect to, e.g. {SERVICE_ENDPOINT} (repeatable)")
    group.add_argument("--listen", metavar="ENDPOINT", action="append", default=[],
                       help=f"endpoint to listen on (repeatable; default {default_listen or 'tcp/127.0.0.1 with a free port'}"
                            f"{' unless --connect or --config is given' if default_listen else ''})")
    group.add_argument("--config", metavar="FILE", default=None,
                       help="a zenoh JSON5 config file (scouting stays off)")
    group.add_argument("--key-root", default=DEFAULT_KEY_ROOT,
                       help=f"key expression prefix (default {DEFAULT_KEY_ROOT!r})")
    group.add_argument("--mode", choices=MODES, default="peer", help="zenoh session mode (default peer)")
    parser.set_defaults(default_listen=default_listen)


def config_from_args(args: argparse.Namespace) -> zenoh.Config:
    """The zenoh.Config that add_zenoh_options' values describe."""
    listen = args.listen or ()
    default = getattr(args, "default_listen", None)
    if not listen and not args.connect and args.config is None and default:
        listen = (default,)
    return loopback_config(listen=listen, connect=args.connect or (), mode=args.mode, config_file=args.config)
