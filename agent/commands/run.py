"""`showme run`: the long-running dialogue service (agent + in-process sim peer by default) on zenoh."""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import sys
import threading
from collections.abc import Callable
from typing import Any

HELP = "run the dialogue agent service on zenoh (with its simulator peer, in a child process, unless --no-sim)"

_LOGGER = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from agent.bus.config import SERVICE_ENDPOINT, add_zenoh_options

    parser.add_argument("--store", metavar="FILE", default=None,
                        help="concept store (SQLite; default $SHOWME_STORE or ~/.local/share/showme/concepts.db)")
    parser.add_argument("--no-sim", action="store_true", help="start no simulator peer (a `showme sim` on the bus serves instead)")
    parser.add_argument("--no-perform", action="store_true", help="learn but do not perform (no pybullet world)")
    parser.add_argument("--perform-in-process", action="store_true",
                        help="plan performances in the agent's process (by default a child process plans them, so "
                             "that a performance does not slow other sessions' turns)")
    parser.add_argument("--sim-in-process", action="store_true",
                        help="run the simulator peer on the agent's own threads (by default a child process runs it, "
                             "so that a performance's physics does not slow other sessions' turns)")
    parser.add_argument("--sim-nice", type=int, default=None, metavar="N",
                        help="lower the simulator child's priority by N (os.nice; default: agent.sim_process.NICE)")
    parser.add_argument("--timeout", type=float, default=300.0, metavar="SECONDS",
                        help="a session waiting this long for the user goes back to idle (default %(default)s)")
    parser.add_argument("--scene", metavar="FILE", help="scene JSON conversations start in (docs/scene.md)")
    parser.add_argument("--instance", help="instance id in alive/agent/<instance> (default: <host>-<pid>)")
    parser.add_argument("--voice", action="store_true",
                        help="also hear audio/<stream_id> (Vosk) and speak every turn on tts/audio/<sid> (piper)")
    parser.add_argument("--vosk-model", metavar="DIR", default=None, help="a Vosk model directory (with --voice)")
    parser.add_argument("--secure", metavar="DIR",
                        help="serve a secure profile (showme secure DIR): TLS, logins and its zenoh ACL; the agent is "
                             "the router unless --connect names one")
    parser.add_argument("--web", action="store_true",
                        help="also serve the browser page on http://127.0.0.1:7480/ (docs/web.md; --web-host, --web-port)")
    from agent.commands.web import add_web_options

    add_web_options(parser, prefix="web-")
    add_zenoh_options(parser, default_listen=SERVICE_ENDPOINT)


def serve(config: Any, keys: Any, *, store_path: str | None, with_sim: bool = True, perform: bool = True,
          timeout_s: float = 300.0, scene: Any = None, instance: str | None = None,
          ready: Callable[[Any], None] | None = None, stop: threading.Event | None = None,
          voice: bool = False, vosk_model: str | None = None, web: dict[str, Any] | None = None,
          may_teach: Any = None, perform_process: bool = True, sim_process: Any = True) -> int:
    """Run the service until `stop` is set, SIGTERM or KeyboardInterrupt; `ready(app)` once it serves.

    `web`: also serve the browser page (agent.web.server.WebServer's host and port) as app.web.
    `may_teach(owner, teaching)`: whether a session of that owner, opened on dialogue/teach/<owner> or not,
    may teach and forget (the secure profile's rule: only teachers' teaching sessions).
    `perform_process`: plan performances in a child process (agent.perform_worker), off the text turns' way.
    `sim_process`: run the simulator peer in a child process (agent.sim_process; a mapping: its options)."""
    from agent.app import open_agent

    from agent.bus.node import stop_on_sigterm, wait_for_stop

    stop = stop_on_sigterm(stop)
    with open_agent(config, keys, store_path=store_path, with_sim=with_sim, perform=perform, timeout_s=timeout_s,
                    scene=scene, instance=instance, voice=voice, vosk_model=vosk_model, may_teach=may_teach,
                    perform_process=perform_process, sim_process=sim_process) as app, \
            contextlib.ExitStack() as page:
        if web is not None:
            from agent.web.server import WebServer, bus_on

            web = dict(web)
            secure = web.pop("secure", None)
            app.web = page.enter_context(secure.server(**web) if secure is not None
                                         else WebServer(bus_on(app.session, keys), **web))
        if ready is not None:
            ready(app)
        wait_for_stop(stop)
    return 0


def run(args: argparse.Namespace) -> int:
    import zenoh

    from agent.bus.config import ConfigError, config_from_args, endpoints
    from agent.bus.keys import BadId, Keys, check_id
    from agent.cli import UsageError
    from agent.store import StoreError
    from sim.scene import SceneError, load_scene

    from agent.bus.secure import ProfileError, read_profile
    from agent.bus.secure import config as secure_config
    from agent.bus.secure import may_teach as profile_may_teach

    may_teach = None
    sim_process: Any = not args.sim_in_process
    try:
        keys = Keys(args.key_root)
        if args.instance is not None:
            check_id(args.instance, "--instance")
        if args.secure:
            profile = read_profile(args.secure)
            keys = Keys(profile["root"])
            may_teach = profile_may_teach(profile)
            if sim_process:  # the simulator logs in as the profile's `sim` user
                from pathlib import Path

                sim_process = {"config_file": str(Path(args.secure) / "sim.json5")}
            config = (secure_config(args.secure, "agent", connect=args.connect) if args.connect
                      else secure_config(args.secure, "router"))
        else:
            config = config_from_args(args)
        if sim_process and args.sim_nice is not None:
            sim_process = {**(sim_process if isinstance(sim_process, dict) else {}), "nice": args.sim_nice}
    except (BadId, ConfigError, ProfileError) as err:
        raise UsageError(str(err)) from None
    if args.timeout <= 0:
        raise UsageError(f"--timeout must be > 0 seconds, got {args.timeout}")
    scene = None
    if args.scene:
        try:
            scene = load_scene(args.scene).to_json()
        except SceneError as err:
            raise UsageError(str(err)) from None

    web = None
    if args.web:
        from agent.web.address import NotLoopback, check_host

        try:
            web = {"host": check_host(args.web_host, authenticated=bool(args.secure)), "port": args.web_port}
        except NotLoopback as err:
            raise UsageError(str(err)) from None
        if args.secure:  # the page logs people in as the profile's users (agent/web/secure.py)
            from agent.web.secure import secure_page

            try:
                web["secure"] = secure_page(args.secure, keys)
            except ProfileError as err:
                raise UsageError(str(err)) from None

    def ready(app: Any) -> None:
        print(json.dumps({"ready": app.agent.node.source, "endpoints": endpoints(config, "listen"),
                          "connect": endpoints(config, "connect"), "keys": keys.prefix, "store": str(app.store.path),
                          "can_perform": app.can_perform, "voice": app.voice is not None,
                          **({"web": app.web.url} if app.web is not None else {})}), flush=True)

    try:
        return serve(config, keys, store_path=args.store, with_sim=not args.no_sim, perform=not args.no_perform,
                     timeout_s=args.timeout, scene=scene, instance=args.instance, ready=ready,
                     voice=args.voice, vosk_model=args.vosk_model, web=web, may_teach=may_teach,
                     perform_process=not args.perform_in_process, sim_process=sim_process)
    except StoreError as err:  # e.g. another agent writes this store
        print(f"showme run: {err.message}", file=sys.stderr)
        return 1
    except zenoh.ZError as err:
        if "Address already in use" not in str(err):
            raise
        taken = ", ".join(endpoints(config, "listen"))
        raise UsageError(f"cannot listen on {taken}: the port is taken (another `showme run`?); give another "
                         "with --listen tcp/127.0.0.1:PORT, or --connect to join the bus there") from None
    except OSError as err:
        if web is None:
            raise
        raise UsageError(str(err.strerror or err)) from None
