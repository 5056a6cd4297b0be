"""`showme router`: a zenoh router (the zenoh runtime in router mode, as zenohd is) for agents and
clients on several machines; `--secure DIR` serves a secure profile's TLS, logins and ACL."""

from __future__ import annotations

import argparse
import json

HELP = "run a zenoh router for several agents and their clients (--secure DIR: the profile's TLS, logins and ACL)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--listen", metavar="ENDPOINT", action="append", default=[],
                        help="endpoint to listen on (default tcp/127.0.0.1:7447; with --secure the profile's)")
    parser.add_argument("--secure", metavar="DIR", help="a secure profile (showme secure): its router.json5")
    parser.add_argument("--config", metavar="FILE", help="a zenoh JSON5 config file (scouting stays off)")


def run(args: argparse.Namespace) -> int:
    import zenoh

    from agent.bus.config import ConfigError, loopback_config
    from agent.bus.node import stop_on_sigterm, wait_for_stop
    from agent.bus.secure import ProfileError, config
    from agent.cli import UsageError

    try:
        if args.secure:
            conf = config(args.secure, "router")
            if args.listen:
                conf.insert_json5("listen/endpoints", json.dumps(args.listen))
        else:
            conf = loopback_config(listen=args.listen or ["tcp/127.0.0.1:7447"], mode="router",
                                   config_file=args.config)
    except (ProfileError, ConfigError) as err:
        raise UsageError(str(err)) from None
    stop = stop_on_sigterm()
    with zenoh.open(conf) as session:
        print(json.dumps({"ready": "router", "zid": str(session.info.zid())}), flush=True)
        wait_for_stop(stop)
    return 0
