"""`showme status`: who is alive on the bus: agents, simulators, trackers, speech workers, clients.

Reads the liveliness tokens alive/<role>/<instance> (docs/api.md) through the client library,
then asks each peer's <role>/<instance>/info. One line a peer, or one JSON object a line with --json.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import IO

from agent.bus.messages import Info
from agent.client import DEFAULT_ENDPOINT, AgentError, Client, NoAgentError, client_config

HELP = f"list the live agents, simulators, trackers and speech workers on the bus (default {DEFAULT_ENDPOINT})"

ROLE_NAMES = {"agent": "agent", "sim": "simulator", "tracker": "tracker", "asr": "speech recogniser",
              "tts": "speech synthesiser", "chat": "client"}
"""What each role is, for a person."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--connect", metavar="ENDPOINT", action="append", default=[],
                        help=f"where to look (repeatable; default {DEFAULT_ENDPOINT})")
    parser.add_argument("--key-root", default="showme", help="key expression prefix (default 'showme')")
    parser.add_argument("--json", action="store_true", help="one JSON object a peer")
    parser.add_argument("--timeout", type=float, default=2.0, metavar="SECONDS",
                        help="how long to wait for tokens and info replies (default %(default)s)")


def run(args: argparse.Namespace) -> int:
    from agent.bus.config import ConfigError
    from agent.bus.keys import BadId
    from agent.cli import UsageError

    try:
        client = Client.connect(config=client_config(args.connect or [DEFAULT_ENDPOINT]), key_root=args.key_root,
                                timeout_s=args.timeout)
    except (BadId, ConfigError, NoAgentError) as err:
        raise UsageError(err.error.message if isinstance(err, NoAgentError) else str(err)) from None
    with client:
        return status(client, sys.stdout, as_json=args.json, timeout_s=args.timeout)


def status(client: Client, out: IO[str], *, as_json: bool = False, timeout_s: float = 2.0) -> int:
    """Print every live peer with what its info says; 0, or 1 when none is alive."""
    peers = client.peers(timeout_s)
    for role, instance in peers:
        try:
            (env,) = client.query(client.keys.info(role, instance), timeout_s=timeout_s)
            info = env.data if isinstance(env.data, Info) else None
        except (AgentError, ValueError):
            info = None  # alive, but its info did not answer (busy, or not a showme peer)
        record = {"role": role, "instance": instance, "what": ROLE_NAMES.get(role, role),
                  "version": info.version if info else None,
                  "capabilities": list(info.capabilities) if info else [], "models": dict(info.models) if info else {}}
        if as_json:
            print(json.dumps(record), file=out)
        else:
            models = ", ".join(f"{k} {v}" for k, v in record["models"].items())
            print(f"{role}/{instance}: {record['what']}" + (f", showme {info.version}" if info else ", no info reply")
                  + (f" ({models})" if models else ""), file=out)
    if not peers and not as_json:
        print(f"nothing alive under {client.keys.prefix}", file=out)
    out.flush()
    return 0 if peers else 1
