"""`showme secure DIR --user NAME --teacher NAME`: make the secure profile (TLS certificates, passwords,
zenoh configs with the access-control list) that `showme run --secure DIR` serves (docs/api.md)."""

from __future__ import annotations

import argparse
import json

HELP = "make a secure profile: TLS, user/password logins and a zenoh ACL (serve it with `showme run --secure DIR`)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("directory", metavar="DIR", help="where the profile goes (kept files are reused)")
    parser.add_argument("--user", metavar="NAME", action="append", default=[],
                        help="a user who may talk to the agent and have it perform what it knows (repeatable)")
    parser.add_argument("--teacher", metavar="NAME", action="append", default=[],
                        help="a user who may also teach new actions and make the agent forget (repeatable)")
    parser.add_argument("--endpoint", default=None, help="where the service listens (default tls/127.0.0.1:7447)")
    parser.add_argument("--host", metavar="NAME", action="append", default=[],
                        help="another name or address of the listening machine for its certificate (repeatable)")
    parser.add_argument("--key-root", default="showme", help="key expression prefix (default %(default)r)")


def run(args: argparse.Namespace) -> int:
    from agent.bus.keys import BadId
    from agent.bus.secure import DEFAULT_ENDPOINT, ProfileError, make_profile
    from agent.cli import UsageError

    users = {u: "user" for u in args.user} | {t: "teacher" for t in args.teacher}
    try:
        profile = make_profile(args.directory, users, root=args.key_root, endpoint=args.endpoint or DEFAULT_ENDPOINT,
                               hosts=args.host)
    except (ProfileError, BadId) as err:
        raise UsageError(str(err)) from None
    print(json.dumps({"profile": args.directory, **profile}))
    return 0
