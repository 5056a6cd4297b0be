"""`showme chat`: a typed conversation with the agent (embedded in this process, or a running `showme run`).

Teach by typed moves, the paper's step-by-step interface: "move the red block to the north
of the green block", "now to its east", ..., "done"; or send a recording with `/demo FILE`
(trajectory CSV, real-demos CSV#selector, or Demonstration JSON: agent.demo_files); or
`/record`, move a block (drag it in `showme sim --gui`, reached with --connect), `/stop`:
what scene/poses showed in between is sent as the demonstration. `/quit` (or a line that is just "quit", "exit" or "bye") ends. Agent turns go to stdout as 'agent: ...'; logs to stderr.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import IO, Any

import zenoh

from agent.bus.keys import Keys
from agent.bus.messages import DialogueTurn, ScenePoses
from agent.core.concepts import Demonstration
from agent.client import DEFAULT_ENDPOINT, AgentError, Client, Conversation, NoAgentError, client_config
from sim.scene import SceneError

HELP = "a typed conversation with the agent: teach by typed moves, /demo FILE or /record ... /stop, then ask it to act"

DEFAULT_TURN_TIMEOUT_S = 60.0
"""How long the client waits for the agent to finish a reply."""


def recorded_binding(frames: list[ScenePoses]) -> dict[str, str]:
    """A binding for a recording of scene/poses: the object that moved farthest from where it
    started is the theme, the object nearest to where the theme ended the landmark (the agent
    keeps its request's own binding when the recording shows those objects)."""
    if not frames:
        return {}
    first = {o.id: o.position for o in frames[0].objects}
    last = {o.id: o.position for o in frames[-1].objects}
    common = [o for o in first if o in last]
    if not common:
        return {}
    theme = max(common, key=lambda o: math.dist(first[o][:2], last[o][:2]))
    others = [o for o in common if o != theme]
    binding = {"theme": theme}
    if others:
        binding["landmark"] = min(others, key=lambda o: math.dist(last[o][:2], last[theme][:2]))
    return binding


def named_as_asked(demo: Demonstration, binding: dict[str, str]) -> Demonstration:
    """The demonstration with its blocks named as the request named them: a recording's
    'stella_artois' moving in the role the request gave 'red' is drawn as the red block, in red.
    Blocks outside the request's roles, and a name the recording already uses, stay as they are."""
    rename = {demo.binding[r]: obj for r, obj in binding.items()
              if r in demo.binding and demo.binding[r] in demo.objects and obj not in demo.objects}
    if not rename or len(set(rename.values())) != len(rename):
        return demo
    return dataclasses.replace(demo, objects=tuple(rename.get(o, o) for o in demo.objects),
                               binding={r: rename.get(o, o) for r, o in demo.binding.items()})


class Pictures:
    """Draws each demonstration and each performance of the conversation (sim/render.py) into
    `folder`, names the file in the chat, and with `show` opens it (or, where there is no
    display, says where it is). The typed demonstrations and the performances are the embedded
    agent's (`session_of` gives its Session); a recording the chat sends itself is drawn too."""

    def __init__(self, folder: str | Path, out: IO[str], *, show: bool = False,
                 session_of: Any = None) -> None:
        self.folder = Path(folder)
        self.out = out
        self.show = show
        self.session_of = session_of
        self.n = 0
        self._demos = 0
        self._performed = 0
        self._looked = 0
        self._placed = 0
        self.written: list[Path] = []
        self._last_seen: Any = None
        self._last_done: Any = None
        self._last_setup: Any = None
        self._sent_one = False

    def _draw(self, what: Any, kind: str, title: str, table_size: tuple[float, float] | None = None) -> Path | None:
        from sim.render import render_png

        self.n += 1
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.folder / f"{self.n:02d}-{kind}.png"
        try:
            render_png(path, what, title=title, table_size=table_size)
        except Exception as err:  # a picture is a courtesy: the conversation goes on without it
            print(f"chat: no picture of the {kind}: {err}", file=self.out, flush=True)
            return None
        self.written.append(path)
        print(f"chat: picture of the {kind}: {path}", file=self.out, flush=True)
        if self.show:
            open_picture(path, self.out)
        return path

    def after(self, client: Conversation) -> None:
        """After a reply: draw what is new in the agent's session (a demonstration taken, a performance)."""
        session = self.session_of(client.sid) if self.session_of is not None else None
        if session is None:
            self._remote(client)
            return
        if session.n_looked > self._looked:
            self._looked = session.n_looked
            self.scene(session)
        if session.n_placed > self._placed:  # "first put the red block ...": the table the demonstration begins on
            self._placed = session.n_placed
            self._draw(session.scene_now(), "start", "where your demonstration begins (north, the back, is up)")
        if session.n_demos > self._demos and session.last_demo is not None:
            self._demos = session.n_demos
            pending = session.pending
            word = pending.concept.replace("_", " ") if pending is not None else "it"
            typed = session.last_demo.source.startswith("typed")  # drawn on the table it was typed on
            shown = named_as_asked(session.last_demo, pending.binding if pending is not None else {})
            self._draw(shown, "demonstration", f"your demonstration of \"{word}\"",
                       tuple(session.scene.table.size) if typed else None)
        if session.n_performed > self._performed:
            self._performed = session.n_performed
            result = session.last_result
            execution = getattr(result, "execution", None)
            if execution is not None:
                done = session.last_done
                word = done.concept.replace("_", " ") if done is not None else "it"
                verdict = "checked" if getattr(result, "ok", False) else "not matched"
                self._draw(execution, "performance", f"the robot performs \"{word}\" in a new scene ({verdict})")

    def _remote(self, client: Conversation) -> None:
        """Without the agent's session at hand (`showme chat --remote`): draw what the agent
        published of it, the demonstration as it understood it (typed moves too) and the
        performance with its executed trajectory."""
        from sim.capture import DemoError, frames_to_demonstration

        seen, done, setup = client.understood, client.performance, client.setup
        if setup is not None and setup is not self._last_setup:  # where the typed demonstration begins
            self._last_setup = setup
            try:
                self._draw(_setup_scene(setup), "start", "where your demonstration begins (north, the back, is up)")
            except (SceneError, ValueError) as err:
                print(f"chat: no picture of where it begins: {err}", file=self.out, flush=True)
        if seen is not None and seen is not self._last_seen:
            self._last_seen = seen
            if self._sent_one:  # a recording the chat sent: drawn already, as it was sent
                self._sent_one = False
            else:
                try:
                    demo = frames_to_demonstration(seen.frames, seen.binding, source="understood")
                except (DemoError, ValueError) as err:
                    print(f"chat: no picture of the demonstration: {err}", file=self.out, flush=True)
                else:
                    self._draw(demo, "demonstration",
                               f"your demonstration of \"{seen.concept.replace('_', ' ')}\" (as I understood it)")
        if done is not None and done is not self._last_done and done.trajectory:
            self._last_done = done
            try:
                execution = frames_to_demonstration(done.trajectory, done.binding, source="performance")
            except (DemoError, ValueError) as err:
                print(f"chat: no picture of the performance: {err}", file=self.out, flush=True)
                return
            verdict = "checked" if done.ok else "not matched"
            self._draw(execution, "performance",
                       f"the robot performs \"{done.concept.replace('_', ' ')}\" in a new scene ({verdict})")

    def scene(self, session: Any) -> Path | None:
        """The table as the agent sees it now (at the start, and on 'what blocks are there?')."""
        return self._draw(session.scene_now(), "scene", "the table as I see it (north, the back, is up)")

    def sent(self, demo: Demonstration) -> None:
        """A recording the chat sent (/demo, /record), when no embedded session draws it."""
        if self.session_of is None:
            self._draw(demo, "demonstration", f"the demonstration sent ({demo.source or 'recording'})")
            self._sent_one = True


def _setup_scene(setup: Any) -> Any:
    """The table of a demo.setup message (where a typed demonstration begins) as a scene to draw."""
    from sim.scene import scene_from_json

    return scene_from_json({"schema": 1, "table": {"size": list(setup.table)},
                            "block_size": setup.frame.objects[0].size if setup.frame.objects else 0.05,
                            "objects": [{"id": o.id, "colour": o.colour, "size": o.size,
                                         "position": [o.position[0], o.position[1]], "yaw": o.yaw or 0.0}
                                        for o in setup.frame.objects]})


def open_picture(path: Path, out: IO[str]) -> bool:
    """Open a picture in the desktop's viewer (xdg-open); where there is no display, say where it is."""
    import os
    import shutil
    import subprocess

    opener = shutil.which("xdg-open")
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) or opener is None:
        why = "no display here" if opener is not None or not os.environ.get("DISPLAY") else "no xdg-open here"
        print(f"chat: {why}: the picture is {path.resolve()}", file=out, flush=True)
        return False
    subprocess.Popen([opener, str(path)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                     start_new_session=True)
    return True


CHAT_COMMANDS = ("/demo", "/record", "/stop", "/help", "/quit", "/exit")
"""What the chat itself reads from a line starting with '/' (/help goes to the agent, which explains)."""

LEAVING = ("quit", "exit", "bye", "goodbye", "good bye")
"""A line that is only one of these (any case, end punctuation) ends the chat as /quit does: a person
typing "exit" at a prompt means the program (to stop a lesson there are "stop" and "cancel")."""


def _leaving(line: str) -> bool:
    return line.lower().strip(" .!") in LEAVING


def converse(client: Conversation, lines: Iterable[str], out: IO[str], *, echo: bool = True,
             player: Any = None, pictures: Pictures | None = None) -> int:
    """Feed `lines` to the agent, printing its turns (and speaking them with `player`, an
    nlg.playback.Player; drawing them with `pictures`); 0 at the end of input or /quit. An input
    the agent could not serve (agent.client.AgentError: it restarted and lost the session, it
    timed out) is reported and the conversation goes on."""
    from sim.capture import Recorder

    with Recorder(client.session, client.keys) as recorder:
        for raw in lines:
            line = raw.strip()
            if not line or line.startswith("#"):
                continue
            if echo:
                print(f"you: {line}", file=out, flush=True)
            if line in ("/quit", "/exit") or _leaving(line):
                break
            if line.startswith("/") and line.split()[0] not in CHAT_COMMANDS:
                print(f"chat: there is no command {line.split()[0]}; the commands are {', '.join(CHAT_COMMANDS)} "
                      "(/demo FILE); anything else is said to the agent", file=out, flush=True)
                continue
            if line.startswith("/demo"):
                turns = _demo_file(client, line[len("/demo"):].strip(), out, pictures)
            elif line == "/record":
                recorder.start()
                print("chat: recording scene/poses: move a block (drag it in the `showme sim --gui` window), "
                      "then /stop", file=out, flush=True)
                continue
            elif line == "/stop":
                turns = _recording(client, recorder, out, pictures)
            else:
                turns = _said(client.say, line, out)
            for turn in turns:
                if turn.text:
                    print(f"agent: {turn.text}", file=out, flush=True)
                    if player is not None:
                        player.say(turn.text)
            if pictures is not None:
                pictures.after(client)
            if player is not None:
                player.wait()  # the reply is heard before the next line is read
    return 0


def _said(send: Any, what: Any, out: IO[str]) -> list[DialogueTurn]:
    """The turns of send(what), or none after saying why the agent could not answer."""
    try:
        return list(send(what))
    except AgentError as err:
        print(f"chat: no reply from the agent: {err}", file=out, flush=True)
        return []


def _demo_file(client: Conversation, spec: str, out: IO[str], pictures: Pictures | None = None
               ) -> list[DialogueTurn]:
    from agent.core.concepts import DemoError
    from agent.demo_files import load_demos
    from sim.capture import demo_message

    if not spec:
        print("chat: /demo needs a file: /demo FILE", file=out, flush=True)
        return []
    try:
        demos = load_demos(spec)
    except (DemoError, OSError, ValueError) as err:
        why = str(err)
        print(f"chat: {why}" if spec in why else f"chat: {spec}: {why}", file=out, flush=True)
        return []
    if pictures is not None:
        pictures.sent(demos[0])
    return _said(client.show, demo_message(demos[0]), out)


def _recording(client: Conversation, recorder: Any, out: IO[str], pictures: Pictures | None = None
               ) -> list[DialogueTurn]:
    """/stop: the frames of scene/poses since /record, sent as the demonstration."""
    from agent.core.concepts import DemoError
    from sim.capture import demo_message, frames_to_demonstration

    if not recorder.is_recording:
        print("chat: not recording: /record first", file=out, flush=True)
        return []
    frames = list(recorder.stop_frames().frames)
    if not frames:
        print("chat: nothing arrived on scene/poses between /record and /stop: no simulator or tracker is "
              "publishing here. Start `showme sim --gui` and connect the chat to it (docs/dialogue.md), or show "
              "me with typed moves or /demo FILE", file=out, flush=True)
        return []
    try:
        demo = frames_to_demonstration(frames, recorded_binding(frames), source="scene/poses recording")
    except DemoError as err:
        hint = (": did a block move? Drag one in the `showme sim --gui` window between /record and /stop"
                if "too short" in str(err) else "")
        print(f"chat: the recording cannot be used ({len(frames)} frame{'s' if len(frames) != 1 else ''}): "
              f"{err}{hint}", file=out, flush=True)
        return []
    print(f"chat: recorded {demo.n_frames} frames over {demo.t[-1]:.1f} s", file=out, flush=True)
    if pictures is not None:
        pictures.sent(demo)
    return _said(client.show, demo_message(demo), out)


def chat(lines: Iterable[str], out: IO[str] = sys.stdout, *, config: zenoh.Config | None = None,
         keys: Keys | None = None, embedded: bool = True, store_path: str | None = None,
         with_sim: bool = False, echo: bool = True, timeout_s: float = DEFAULT_TURN_TIMEOUT_S,
         player: Any = None, pictures: str | Path | None = None, show: bool = False, intro: bool = False) -> int:
    """A conversation: against the embedded stack (agent in this process) or, with embedded=False,
    against a service reached through `config` (default: tcp/127.0.0.1:7447); `player` (an
    nlg.playback.Player) speaks the replies. Both go through the client library (agent.client).
    `pictures` is the folder the demonstrations and performances are drawn into (None: none
    drawn), `show` opens each; `intro` first prints what the person can do and the scene in words."""
    from agent.bus.config import loopback_config

    keys = keys or Keys()
    if embedded:
        from agent.app import embedded as embedded_client

        opened = embedded_client(config=config or loopback_config(), keys=keys, store_path=store_path,
                                 with_sim=with_sim, timeout_s=timeout_s)
    else:
        opened = Client.connect(config=config or client_config(DEFAULT_ENDPOINT), key_root=keys.root,
                                timeout_s=timeout_s)
    with opened as client, client.conversation() as conversation:
        app = getattr(client, "app", None)  # the embedded service: its sessions hold what to draw
        sessions = app.agent.sessions if app is not None else None
        drawer = None if pictures is None else Pictures(pictures, out, show=show,
                                                         session_of=sessions.get if sessions is not None else None)
        if intro:
            _intro(out, sessions.get(conversation.sid) if sessions is not None else None, drawer)
        return converse(conversation, lines, out, echo=echo, player=player, pictures=drawer)


def _intro(out: IO[str], session: Any, pictures: Pictures | None = None) -> None:
    """What the person can do (one short paragraph) and, when the agent is here, the scene in
    words (and, with `pictures`, drawn)."""
    from nlg.replies import intro

    print(intro(), file=out, flush=True)
    if session is not None:
        print(session._scene_words(None), file=out, flush=True)
        if pictures is not None:
            pictures.scene(session)
    print("", file=out, flush=True)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from agent.bus.config import add_zenoh_options

    parser.add_argument("--remote", action="store_true",
                        help=f"talk to a running `showme run` (at --connect, default {DEFAULT_ENDPOINT}) "
                             "instead of an embedded agent")
    parser.add_argument("--store", metavar="FILE", default=None, help="concept store of the embedded agent")
    parser.add_argument("--sim", action="store_true", help="also run the simulator peer in the embedded stack")
    parser.add_argument("--script", metavar="FILE", help="read the user's lines from FILE instead of stdin")
    parser.add_argument("--pictures", metavar="DIR", default="out/chat",
                        help="draw each demonstration and performance into DIR (default out/chat)")
    parser.add_argument("--no-pictures", action="store_true", help="draw no pictures")
    parser.add_argument("--show", action="store_true",
                        help="open each picture in the desktop's viewer (where there is no display, print its path)")
    parser.add_argument("--voice", action="store_true",
                        help="speak the agent's replies (piper, espeak-ng as the fallback) on the speakers")
    parser.add_argument("--output-device", metavar="NAME|INDEX",
                        help="PortAudio output device for --voice: its index or (part of) its name (default: the default output)")
    parser.add_argument("--wav-dir", metavar="DIR",
                        help="with --voice, also write each spoken reply as DIR/reply-NN.wav; with no output "
                             "device, only that")
    add_zenoh_options(parser)


def run(args: argparse.Namespace) -> int:
    from agent.bus.config import ConfigError, config_from_args
    from agent.bus.keys import BadId
    from agent.cli import UsageError

    try:
        keys = Keys(args.key_root)
        if args.remote and not args.config:  # a zenoh client of the service: fails at once when nothing listens
            config = client_config(args.connect or [DEFAULT_ENDPOINT])
        else:
            config = config_from_args(args)
    except (BadId, ConfigError) as err:
        raise UsageError(str(err)) from None
    if args.script:
        try:
            with open(args.script, encoding="utf-8") as f:
                lines = f.read().splitlines()
        except OSError as err:
            raise UsageError(f"{args.script}: {err.strerror}") from None
        echo = True
    else:
        lines = _stdin_lines()
        echo = not sys.stdin.isatty()
        if not echo and not getattr(args, "debug", False):
            quiet_logs()  # at a terminal the person reads the conversation, not the service's log
    player = contextlib.nullcontext(None)
    if not args.voice:
        if args.output_device or args.wav_dir:
            raise UsageError("--output-device and --wav-dir go with --voice")
    else:
        from nlg.playback import NoOutputDevice, Player, output_device

        from nlu.audio import parse_device

        device = parse_device(args.output_device)
        play = True
        try:
            output_device(device)
        except NoOutputDevice as err:
            if args.output_device or not args.wav_dir:
                raise UsageError(f"{err}; --wav-dir DIR writes the spoken replies as WAV files instead") from None
            play = False
            print(f"showme chat: {err}: the replies go to {args.wav_dir} only", file=sys.stderr, flush=True)

        def said_so(message: str) -> None:
            print(f"showme chat: speech output stopped ({message}); the chat goes on in text", file=sys.stderr,
                  flush=True)

        player = Player(device, wav_dir=args.wav_dir, play=play, on_error=said_so)
    with player as speaker:
        try:
            return chat(lines, sys.stdout, config=config, keys=keys, embedded=not args.remote, store_path=args.store,
                        with_sim=args.sim, echo=echo, player=speaker,
                        pictures=None if args.no_pictures else args.pictures, show=args.show,
                        intro=args.sim or sys.stdin.isatty())
        except NoAgentError as err:
            raise UsageError(err.error.message) from None


def quiet_logs() -> None:
    """Keep the embedded service's log lines out of a conversation at a terminal: its warnings name
    the error codes a program gets (`error/agent/<sid>: too_long: ...`) while the person already reads
    the same thing in plain words from the agent; errors still show, and --debug shows everything."""
    import logging

    logging.getLogger().setLevel(logging.ERROR)


def _stdin_lines() -> Iterable[str]:
    interactive = sys.stdin.isatty()
    while True:
        if interactive:
            print("you> ", end="", flush=True)
        line = sys.stdin.readline()
        if not line:
            return
        yield line
