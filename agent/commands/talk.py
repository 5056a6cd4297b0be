"""`showme talk TURN1.wav TURN2.wav ...`: a spoken conversation from WAV turns, against the embedded stack.

Each WAV turn is streamed on ``audio/<stream_id>`` in 100 ms chunks (the audio protocol,
docs/api.md) to the speech adapter (agent/voice.py), which recognizes it with the grammar the
dialogue expects and hands it to the agent; a turn that is a demonstration file (``.json``,
``.csv``, ``FILE.csv#selector``: agent.demo_files) is sent on ``demo/<sid>``. The transcript goes
to stdout (``you: <text as recognized> (confidence 0.93)``, ``agent: ...``), and the agent's
spoken replies are written as WAV files into ``--out DIR`` next to ``transcript.txt``. A bad
turn (an unreadable WAV, a missing demo) gets one ``talk: FILE: reason`` line and the
conversation goes on with the next turn; the exit status is then 1.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import zenoh

from agent.bus.keys import Keys
from agent.bus.messages import AsrTranscript, AudioKind
from agent.bus.node import Inbox

HELP = "a spoken conversation from WAV turns (and demo files), against the embedded agent; writes its spoken replies"

DEFAULT_TURN_TIMEOUT_S = 60.0
"""How long to wait for the agent's reply to one turn."""

TRANSCRIPT_WAIT_S = 1.0
"""How long a turn waits for its transcript when the agent's reply was delivered before it."""

DEMO_SUFFIXES = (".json", ".csv")
"""A turn with one of these suffixes (or a '#selector') is a demonstration, not audio."""


def is_demo_spec(spec: str) -> bool:
    """Whether a turn names a demonstration file rather than audio."""
    path = spec.partition("#")[0]
    return "#" in spec or Path(path).suffix.lower() in DEMO_SUFFIXES


@dataclass
class TurnLog:
    """What happened in one turn, for callers (tests, bench)."""

    spec: str
    """The turn as given (a WAV or a demo file)."""
    heard: list[AsrTranscript] = field(default_factory=list)
    """What the recognizer heard (empty for a demo or a bad turn)."""
    agent: list[str] = field(default_factory=list)
    """The agent's turns' texts (the adapter's own confirmation questions included)."""
    turns: list[Any] = field(default_factory=list)
    """The agent's turns themselves (agent.bus.messages.DialogueTurn)."""
    wavs: list[Path] = field(default_factory=list)
    """The spoken replies written."""
    error: str | None = None
    """Why the turn could not be used, if it could not."""
    reply_s: float | None = None
    """From the end of the turn's audio being sent to the agent's last turn in reply (s)."""


class SpokenDialogue:
    """The client side of a spoken conversation on a zenoh session with an agent and a voice adapter."""

    def __init__(self, session: zenoh.Session, keys: Keys, *, timeout_s: float = DEFAULT_TURN_TIMEOUT_S,
                 out_dir: Path | None = None, stream_id: str = "talk", speak: bool = True) -> None:
        self.session = session
        self.keys = keys
        self.timeout_s = timeout_s
        self.out_dir = out_dir
        self.stream_id = stream_id
        self.speak = speak
        self.client: Any = None
        self.log: list[TurnLog] = []
        self._heard: Inbox | None = None
        self._tts: Inbox | None = None
        self._n_wavs = 0

    def __enter__(self) -> "SpokenDialogue":
        from agent.client import Client

        self.client = Client(self.session, self.keys, timeout_s=self.timeout_s).conversation()
        self._heard = Inbox(self.session, self.keys.asr_transcript(self.client.sid)).__enter__()
        self._tts = Inbox(self.session, self.keys.tts_audio(self.client.sid)).__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        for inbox in (self._heard, self._tts):
            if inbox is not None:
                inbox.__exit__()
        if self.client is not None:
            self.client.__exit__(*exc)

    @property
    def sid(self) -> str:
        return self.client.sid

    def say_pcm(self, pcm: bytes, log: TurnLog, *, realtime: bool = False) -> None:
        """Stream 16 kHz s16le PCM as one audio stream (paced like a microphone with
        `realtime`); the agent's reply into `log`, `log.reply_s` timed from the stream's end."""
        from agent.voice import publish_audio

        publish_audio(self.session, self.keys.audio(self.stream_id), pcm, self.sid, source="chat/talk",
                      realtime=realtime)
        t0 = time.perf_counter()
        turns = self.client.collect()
        log.reply_s = time.perf_counter() - t0
        items = self._heard.drain()
        if not items:  # the transcript precedes the reply, but on another key: it can be delivered after it
            first = self._heard.get(TRANSCRIPT_WAIT_S)
            items = [first, *self._heard.drain()] if first is not None else []
        log.heard = [item.message(AsrTranscript).data for item in items]
        self._replies(turns, log)

    def show(self, demo: Any, log: TurnLog) -> None:
        """Send a demonstration; the agent's reply into `log`."""
        from sim.capture import demo_message

        self._replies(self.client.show(demo_message(demo)), log)

    def _replies(self, turns: Iterable[Any], log: TurnLog) -> None:
        turns = list(turns)
        log.turns.extend(turns)
        texts = [t.text for t in turns if t.text]
        log.agent.extend(texts)
        if self.speak and self.out_dir is not None:
            for _ in texts:
                log.wavs.append(self._receive_speech())

    def _receive_speech(self) -> Path:
        """Collect one spoken turn (start .. stop on tts/audio/<sid>) into a WAV file."""
        from agent.voice import parse_audio_attachment
        from nlu.audio import write_wav

        pcm = bytearray()
        started = False
        deadline = time.monotonic() + self.timeout_s
        while True:
            item = self._tts.get(max(0.0, deadline - time.monotonic()))
            if item is None:
                raise TimeoutError(f"timed out after {self.timeout_s:g} s waiting for the agent's speech")
            meta = parse_audio_attachment(item.attachment)
            if meta["kind"] is AudioKind.START:
                pcm, started = bytearray(), True
            elif meta["kind"] is AudioKind.CHUNK and started:
                pcm += item.payload
            elif meta["kind"] is AudioKind.STOP and started:
                break
        self._n_wavs += 1
        return write_wav(self.out_dir / f"agent-{self._n_wavs:02d}.wav", bytes(pcm))

    def turn(self, spec: str) -> TurnLog:
        """One turn: a WAV file spoken, or a demonstration file shown."""
        from agent.core.concepts import DemoError
        from agent.demo_files import load_demos
        from nlu.audio import AudioError, load_pcm16k

        log = TurnLog(spec)
        self.log.append(log)
        if is_demo_spec(spec):
            try:
                demos = load_demos(spec)
            except (DemoError, OSError, ValueError) as err:
                log.error = str(err)
                return log
            self.show(demos[0], log)
            return log
        try:
            pcm = load_pcm16k(spec)
        except AudioError as err:
            log.error = str(err)
            return log
        self.say_pcm(pcm, log)
        return log


def print_turn(log: TurnLog, out: IO[str]) -> None:
    """The transcript lines of one turn."""
    if log.error is not None:
        print(f"talk: {log.spec}: {log.error}" if not log.error.startswith(log.spec) else f"talk: {log.error}",
              file=out, flush=True)
        return
    if is_demo_spec(log.spec):
        print(f"you: [demonstrates: {log.spec}]", file=out, flush=True)
    for t in log.heard:
        conf = t.confidence if t.confidence is not None else \
            (sum(w.conf for w in t.words) / len(t.words) if t.words else 0.0)
        print(f"you: {t.text or '[nothing recognized]'} (confidence {conf:.2f})", file=out, flush=True)
    for i, text in enumerate(log.agent):
        wav = f"  [{log.wavs[i].name}]" if i < len(log.wavs) else ""
        print(f"agent: {text}{wav}", file=out, flush=True)


def talk(turns: Sequence[str], out: IO[str] = sys.stdout, *, out_dir: str | Path | None = "talk",
         config: zenoh.Config | None = None, keys: Keys | None = None, store_path: str | Path | None = None,
         with_sim: bool = False, perform: bool = True, vosk_model: str | None = None, speak: bool = True,
         timeout_s: float = DEFAULT_TURN_TIMEOUT_S) -> int:
    """Hold the conversation; 0 when every turn could be used, 1 when some could not."""
    from agent.app import open_agent
    from agent.bus.config import loopback_config
    from agent.voice import TALK_SCENE, scene_line

    keys = keys or Keys()
    config = config or loopback_config()
    # Turns whose file is not there are said before the agent and its models are loaded (8-10 s),
    # and the conversation goes on without them as it does past any other bad turn.
    missing = [spec for spec in turns if not Path(spec.partition("#")[0]).exists()]
    for spec in missing:
        print(f"talk: {spec.partition('#')[0]}: no such file", file=out, flush=True)
    turns = [spec for spec in turns if spec not in missing]
    if not turns:
        return 1
    folder = Path(out_dir) if out_dir is not None else None
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
    with open_agent(config, keys, store_path=store_path, with_sim=with_sim, perform=perform, voice=True,
                    vosk_model=vosk_model, speak=speak, scene=TALK_SCENE) as app, \
            SpokenDialogue(app.session, keys, timeout_s=timeout_s, out_dir=folder, speak=speak) as dialogue:
        print(f"talk: {scene_line(TALK_SCENE)}", file=out, flush=True)
        for spec in turns:
            print_turn(dialogue.turn(spec), out)
        if folder is not None:
            import io

            text = io.StringIO()
            for log in dialogue.log:
                print_turn(log, text)
            (folder / "transcript.txt").write_text(text.getvalue(), encoding="utf-8")
        return 1 if missing or any(log.error for log in dialogue.log) else 0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from agent.bus.config import add_zenoh_options

    parser.add_argument("turns", nargs="+", metavar="TURN",
                        help="the user's turns in order: audio files (WAV/FLAC/OGG), or demonstration files "
                             "(.json, .csv, FILE.csv#selector)")
    parser.add_argument("--out", metavar="DIR", default="talk",
                        help="write the agent's spoken replies (agent-NN.wav) and transcript.txt here (default %(default)s)")
    parser.add_argument("--no-speech", action="store_true",
                        help="do not synthesize the agent's replies (--out then gets transcript.txt only)")
    parser.add_argument("--store", metavar="FILE", default=None, help="concept store of the embedded agent")
    parser.add_argument("--no-perform", action="store_true", help="learn but do not perform (no pybullet world)")
    parser.add_argument("--vosk-model", metavar="DIR", help="Vosk model directory")
    parser.add_argument("--timeout", type=float, default=DEFAULT_TURN_TIMEOUT_S, metavar="SECONDS",
                        help="wait this long for the agent's reply to a turn (default %(default)s)")
    add_zenoh_options(parser)


def run(args: argparse.Namespace) -> int:
    from agent.bus.config import ConfigError, config_from_args
    from agent.bus.keys import BadId
    from agent.cli import UsageError
    from nlu.models import ModelError, find_vosk_model

    try:
        keys = Keys(args.key_root)
        config = config_from_args(args)
        find_vosk_model(args.vosk_model)
    except (BadId, ConfigError, ModelError) as err:
        raise UsageError(str(err)) from None
    if args.timeout <= 0:
        raise UsageError(f"--timeout must be > 0 seconds, got {args.timeout}")
    return talk(args.turns, sys.stdout, out_dir=args.out, config=config, keys=keys,
                store_path=args.store, perform=not args.no_perform, vosk_model=args.vosk_model,
                speak=not args.no_speech, timeout_s=args.timeout)
