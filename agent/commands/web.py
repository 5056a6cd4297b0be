"""`showme web`: the browser page (docs/web.md): the table, the conversation, drag to demonstrate,
push-to-talk, what it knows.

By default the whole stack runs in this process (agent, concept store, simulator, and with the
voice the Vosk recogniser and piper), and the page is served on http://127.0.0.1:7480/. With
--remote the page bridges to a running `showme run` reached with --connect (`showme run --web`
serves the page from the service itself). With --secure DIR (a profile of `showme secure`) the
page is served over HTTPS with the profile's certificate, each person logs in with their user name
and password, and speaks to the bus as that user (agent/web/secure.py).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import sys
import threading
from collections.abc import Callable
from typing import Any

HELP = "the browser page: see the table, talk or type, drag a block to demonstrate (http://127.0.0.1:7480/)"


def _port(text: str) -> int:
    """argparse type of a TCP port: 0..65535 (0: the kernel picks a free one)."""
    port = int(text)
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"a port is 0..65535, got {port}")
    return port


def add_web_options(parser: argparse.ArgumentParser, *, prefix: str = "") -> None:
    """--host/--port (or --web-host/--web-port for `showme run --web`)."""
    from agent.web.address import DEFAULT_HOST, DEFAULT_PORT

    group = parser.add_argument_group("web page")
    group.add_argument(f"--{prefix}host", default=DEFAULT_HOST, metavar="ADDRESS",
                       help="where the page listens (default %(default)s: this machine only; another address needs "
                            "the secure profile's authentication, --secure)")
    group.add_argument(f"--{prefix}port", type=_port, default=DEFAULT_PORT, metavar="PORT",
                       help="the page's TCP port (default %(default)s; 0 picks a free one)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from agent.bus.config import add_zenoh_options

    add_web_options(parser)
    parser.add_argument("--remote", action="store_true",
                        help="bridge to a running `showme run` (reached with --connect) instead of starting the agent here")
    parser.add_argument("--store", metavar="FILE", default=None, help="concept store of the agent started here")
    parser.add_argument("--no-voice", action="store_true",
                        help="without speech: no recogniser for the talk button, no spoken replies")
    parser.add_argument("--vosk-model", metavar="DIR", default=None, help="a Vosk model directory")
    parser.add_argument("--secure", metavar="DIR", default=None,
                        help="a secure profile (showme secure DIR): HTTPS, each person logs in as a user of the profile "
                             "and talks to the agent as that user; needed to listen beyond loopback. The agent started "
                             "here is the profile's router; with --remote the page joins `showme run --secure DIR`")
    # the page's own zenoh session: port 0 is the kernel's free port at the bind itself (nobody needs to
    # know it: the page and the agent share the process); --listen when others must join this bus
    add_zenoh_options(parser, default_listen="tcp/127.0.0.1:0")


def ready_line(url: str, **extra: Any) -> str:
    return json.dumps({"ready": "web", "url": url, **extra})


def serve_web(session_factory: Callable[[], contextlib.AbstractContextManager[Any]], keys: Any, *, host: str,
              port: int, ready: Callable[[str], None] | None = None, stop: threading.Event | None = None,
              secure: Any = None) -> int:
    """Serve the page on the zenoh session that `session_factory()` opens (an object with a
    `session` attribute, or a zenoh session) until `stop` is set, SIGTERM or KeyboardInterrupt.
    With `secure` (agent.web.secure.SecurePage) the page logs people in and each user has a zenoh
    session of its own; `session_factory()` then only runs the agent, if any, while the page serves."""
    from agent.web.bus import WebBus
    from agent.web.server import WebServer

    stop = stop or threading.Event()
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, lambda *_: stop.set())
    opened_session: list[Any] = []
    # The port is taken before the agent starts: a busy port is said at once, not after loading models.
    if secure is not None:
        web = secure.server(host=host, port=port)
    else:
        web = WebServer(lambda *, user="", **callbacks: WebBus(opened_session[0], keys, **callbacks), host=host,
                        port=port)
    try:
        with session_factory() as opened:
            opened_session.append(getattr(opened, "session", opened))
            with web:
                if ready is not None:
                    ready(web.url)
                try:
                    while not stop.wait(0.5):
                        pass
                except KeyboardInterrupt:
                    pass
    finally:
        web.close()
    return 0


def run(args: argparse.Namespace) -> int:
    from agent.bus.config import ConfigError, config_from_args
    from agent.bus.keys import BadId, Keys
    from agent.cli import UsageError
    from agent.web.address import NotLoopback, check_host

    try:
        keys = Keys(args.key_root)
        config = config_from_args(args)
    except (BadId, ConfigError) as err:
        raise UsageError(str(err)) from None
    if args.remote and not args.connect and not args.secure:
        raise UsageError("--remote needs --connect ENDPOINT (where `showme run` listens)")
    if args.remote and (args.store or args.vosk_model):
        raise UsageError("--store and --vosk-model are for the agent started here, not with --remote")
    try:
        check_host(args.host, authenticated=args.secure is not None)
    except NotLoopback as err:
        raise UsageError(str(err)) from None
    secure = None
    if args.secure is not None:
        from agent.bus.secure import ProfileError, read_profile
        from agent.web.secure import secure_page

        try:
            keys = Keys(read_profile(args.secure)["root"])
            secure = secure_page(args.secure, keys, connect=args.connect if args.remote else ())
        except ProfileError as err:
            raise UsageError(str(err)) from None

    if secure is not None and args.remote:
        def opened() -> Any:
            return contextlib.nullcontext()
    elif secure is not None:
        from agent.app import open_agent
        from agent.bus.secure import config as secure_config
        from agent.bus.secure import may_teach, read_profile

        def opened() -> Any:  # the agent is the profile's router; the users' sessions log in to it
            return open_agent(secure_config(args.secure, "router"), keys, store_path=args.store, with_sim=True,
                              voice=not args.no_voice, vosk_model=args.vosk_model,
                              may_teach=may_teach(read_profile(args.secure)))
    elif args.remote:
        def opened() -> Any:
            return zenoh.open(config)
    else:
        from agent.app import open_agent

        def opened() -> Any:
            return open_agent(config, keys, store_path=args.store, with_sim=True, voice=not args.no_voice,
                              vosk_model=args.vosk_model)

    def ready(url: str) -> None:
        extra = {"ca": secure.ca, "users": sorted(secure.users)} if secure is not None else {}
        print(ready_line(url, remote=bool(args.remote), voice=not args.no_voice, **extra), flush=True)
        print(f"showme web: open {url} in a browser (Ctrl-C stops)", file=sys.stderr, flush=True)
        if secure is not None:
            print(f"showme web: log in with a user name and password of the profile ({', '.join(sorted(secure.users))}:"
                  f" {args.secure}/passwords.txt); the browser must trust {secure.ca}", file=sys.stderr, flush=True)

    from nlu.models import ModelError

    import zenoh

    from agent.bus.config import endpoints

    try:
        return serve_web(opened, keys, host=args.host, port=args.port, ready=ready, secure=secure)
    except zenoh.ZError as err:
        if "Address already in use" not in str(err):
            raise
        taken = ", ".join(endpoints(config, "listen")) if secure is None else "the secure profile's endpoint"
        raise UsageError(f"cannot listen on {taken}: the port is taken; give another with --listen "
                         "tcp/127.0.0.1:PORT") from None
    except OSError as err:
        raise UsageError(str(err.strerror or err)) from None
    except ModelError as err:
        raise UsageError(f"{err}; or start the page without speech: --no-voice") from None
