"""`showme lesson`: the paper's learning scenario end to end, with no person present.

The embedded stack (agent, concept store, simulator peer, and the voice adapter: Vosk
and piper) runs on a zenoh peer session on loopback. A scripted user, as a second zenoh
peer, speaks (piper-synthesized audio streamed on audio/<stream_id>, or typed text with
--text) "Can you move the red block around the green block?"; when the agent asks for
a demonstration, a real recording
(../shared/data/real_demos) is replayed through the tracker peer on scene/poses and
captured; the user answers each question truthfully (from the other recordings of the
same action, agent.teacher); the agent performs the action in a new scene. The
transcript, the learned concept and pictures of the demonstration and of the
performance are written out.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import tempfile
import threading
from pathlib import Path
from typing import IO

import zenoh

from agent import realdata
from agent.bus.config import free_port, loopback_config
from agent.bus.keys import Keys
from agent.bus.messages import Act, Expects
from agent import cli
from agent.cli import UsageError
from agent.core.concepts import DemoError
from agent.teacher import TruthfulTeacher

HELP = "run the paper's scenario end to end over zenoh with a scripted user; write transcript, concept, pictures"

ACTION_WORDS = {"SlideAround": "around", "SlideToward": "toward", "SlideAway": "away from",
                "SlideNext": "next to", "SlidePast": "past"}


def add_arguments(p) -> None:
    p.add_argument("--demo", default="SlideAround:Session1:0",
                   help="the recording shown, Action:Session:index (default %(default)s)")
    p.add_argument("--data", default=None, help="the real-demos CSV (default data/real_demos/slide_demos_dev.csv)")
    p.add_argument("--out", default="out/lesson", help="folder for transcript, concept and pictures (default %(default)s)")
    p.add_argument("--speed", type=cli.positive, default=4.0, help="replay speed of the recording (default %(default)s)")
    p.add_argument("--seed", type=cli.seed, default=0, help="seed of the new scene the agent performs in")
    p.add_argument("--text", action="store_true", help="type the user's turns instead of speaking them")
    p.add_argument("--vosk-model", default=None, help="a Vosk model directory (default: the one setup fetched)")


def _replay(session: zenoh.Session, keys: Keys, data: str, selector: str, speed: float):
    """Replay one recording through the tracker peer and capture it from scene/poses."""
    from sim.capture import Recorder, frames_to_demonstration
    from sim.tracker import ReplaySource, Tracker, real_demo_frames

    frames, binding = real_demo_frames(data, selector, {"theme": "red", "landmark": "green"})
    with Recorder(session, keys) as recorder, Tracker(session, ReplaySource(frames), keys, speed=speed) as tracker:
        recorder.start(source=tracker.node.source)  # not the built-in simulator's frames at rest meanwhile
        done = threading.Event()
        worker = threading.Thread(target=lambda: (tracker.run(), done.set()), daemon=True)
        worker.start()
        worker.join(timeout=120)
        from agent.bus.node import wait_until

        # the recorder sees every frame the tracker sent before it is stopped
        wait_until(lambda: recorder.n_frames >= tracker.n_published, 10, "the recording to arrive")
        capture = recorder.stop_frames()
    return frames_to_demonstration(capture.frames, binding, source=f"tracker replay of {selector}")


class _SpokenUser:
    """The scripted user's voice: piper speaks each turn, streamed to the agent's ears."""

    def __init__(self, session: zenoh.Session, keys: Keys, out_dir: Path):
        self.session, self.keys, self.out_dir = session, keys, out_dir

    def __enter__(self) -> "_SpokenUser":
        from agent.commands.talk import SpokenDialogue
        from nlg.tts import Speaker

        # no sampling noise in the voice: the same lesson sounds the same every time
        self.speaker = Speaker(noise_scale=0.0, noise_w_scale=0.0).__enter__()
        self.dialogue = SpokenDialogue(self.session, self.keys, timeout_s=120, out_dir=self.out_dir).__enter__()
        self.client = self.dialogue.client
        self.heard: list[str] = []
        return self

    def __exit__(self, *exc) -> None:
        self.dialogue.__exit__(*exc)
        self.speaker.__exit__(*exc)

    @property
    def transcript(self):
        return self.client.transcript

    def say(self, text: str):
        from agent.commands.talk import TurnLog
        from agent.voice import publish_audio

        pcm, _ = self.speaker.synthesize(text, rate=16000)
        log = TurnLog(text)
        self.client.transcript.append(("user", text))
        publish_audio(self.session, self.keys.audio("lesson"), pcm, self.client.sid, source="lesson/user")
        turns = self.client.collect()
        log.heard = [item.message().data for item in self.dialogue._heard.drain()]
        self.heard.extend(h.text for h in log.heard if getattr(h, "is_final", True))
        self.dialogue._replies(turns, log)
        # the agent's ears may ask back ("Did you say ...?"): the user says yes, it was
        if turns and turns[-1].text.startswith("Did you say"):
            return self.say("Yes.")
        return turns

    def show(self, demo):
        return self.client.show(demo)


def lesson(selector: str, data: str | None, out_dir: str, speed: float = 4.0, seed: int = 0,
           out: IO[str] = sys.stdout, voice: bool = True, vosk_model: str | None = None) -> int:
    from agent.app import open_agent
    from agent.client import Client
    from sim.capture import demo_message

    try:
        data_path = Path(data) if data else realdata.default_path()
        demos = realdata.load(data_path)
        shown = realdata.select(demos, selector)
    except FileNotFoundError:
        raise UsageError(f"{data_path}: no such file") from None
    except DemoError as err:
        raise UsageError(str(err)) from None
    if voice:
        from nlu.models import ModelError, find_vosk_model

        try:
            find_vosk_model(vosk_model)
        except ModelError as err:
            raise UsageError(str(err)) from None
    if len(shown) != 1:
        raise UsageError(f"--demo must name one recording as Action:Session:index, got {selector!r}")
    shown = shown[0]
    word = ACTION_WORDS.get(shown.action, shown.action.lower())
    teacher = TruthfulTeacher.from_demos([d.demo for d in demos if d.action == shown.action and d is not shown],
                                         ("theme", "landmark"))
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    keys = Keys()
    speech = folder / "speech"
    if voice:
        speech.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp, \
            open_agent(loopback_config(listen=[endpoint]), keys, store_path=Path(tmp) / "concepts.db",
                       seed=seed, voice=voice, vosk_model=vosk_model) as app, \
            zenoh.open(loopback_config(connect=[endpoint])) as user_session, \
            (_SpokenUser(user_session, keys, speech) if voice else Client(user_session, keys, timeout_s=120).conversation()) as user:
        turns = user.say(f"Can you move the red block {word} the green block?")
        demo = None
        if turns[-1].expects == Expects.DEMONSTRATION:
            demo = _replay(user_session, keys, str(data_path), shown.selector, speed)
            turns = user.show(demo_message(demo))
        while turns and turns[-1].act == Act.ASK_CONFIRM and turns[-1].question:
            turns = user.say(teacher.reply(turns[-1].question))
        performed = any(t.act == Act.PERFORM_DONE for t in turns)
        concept = next(iter(app.store.all()), None)  # the lesson's store began empty: its one concept ('next_to')
        result = app.performer.last if app.performer is not None else None
        lines = [f"{'Human' if who == 'user' else 'Robot'}: {text}" for who, text in user.transcript]
        if voice:
            lines.append("")
            lines.append("What the agent heard (Vosk): " + " | ".join(user.heard))
    (folder / "transcript.txt").write_text("\n".join(lines) + "\n")
    written = [folder / "transcript.txt"]
    if concept is not None:
        (folder / "concept.json").write_text(json.dumps(concept.to_json(), indent=1) + "\n")
        written.append(folder / "concept.json")
    try:
        from sim.render import render_png

        # the recording as the agent saw it, its blocks named as the user named them (red, green)
        render_png(folder / "demonstration.png", demo if demo is not None else shown.demo,
                   title=f"the demonstration of \"{word}\" (the recording {shown.selector})")
        written.append(folder / "demonstration.png")
        if result is not None and result.execution is not None:
            render_png(folder / "performance.png", result.execution, setup=result.setup,
                       title=f"the robot performs \"{word}\" in a new scene ({'checked' if result.ok else 'not matched'})")
            written.append(folder / "performance.png")
    except Exception as err:  # pictures are a courtesy: the lesson stands without them
        print(f"showme lesson: no picture: {err}", file=sys.stderr)
    out.write("\n".join(lines) + "\n\n")
    out.write("Wrote " + ", ".join(str(p) for p in written) + "\n")
    return 0 if performed and concept is not None else 1


def run(args) -> int:
    return lesson(args.demo, args.data, args.out, speed=args.speed, seed=args.seed, voice=not args.text,
                  vosk_model=args.vosk_model)
