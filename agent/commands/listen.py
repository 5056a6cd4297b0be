"""`showme listen`: talk to the agent through a microphone (sounddevice / PortAudio), against the embedded stack.

The capture device is opened at its own rate (PortAudio's default sample rate for it, e.g.
44.1 or 48 kHz) with up to two channels, as s16; each block is mixed down to mono and
resampled with soxr (streaming, HQ) to 16 kHz, then published in 100 ms chunks on ``audio/mic``
with the audio protocol, exactly as a remote microphone client would; the speech adapter
(agent/voice.py) does the rest. What was heard (``you: ...``) and the agent's turns
(``agent: ...``) are printed. It stops at Ctrl-C, after ``--seconds``, after the agent's
``--turns``-th turn, or at the end of input (a device giving audio faster than time passes has no
clock: an ALSA file PCM past the end of its infile; docs/speech.md). Without a capture device, or with a
``--device`` that is not one, it says so (listing the input devices) and exits with status 2.
"""

from __future__ import annotations

import argparse
import contextlib
import queue
import sys
import time
from typing import IO, Any

import numpy as np

from nlu.audio import devices, find_device, parse_device

HELP = "talk to the agent through the microphone (needs a capture device)"

RATE = 16000
"""Rate of the audio on the bus (and of the recognizer)."""

BLOCK = 1600
"""Samples per published chunk (100 ms at 16 kHz)."""

MAX_CHANNELS = 2
"""Channels opened at most (mixed down to mono): a stereo-only device is opened as stereo."""

CLOCK_SLACK_S = 1.0
"""Audio a device may give ahead of the wall clock (start-up buffering, clock drift) before listen
decides it has no clock and its input has ended (an ALSA file PCM at the end of its infile gives
PortAudio its last buffer again, as fast as it is read)."""

LINGER_S = 3.0
"""After the end of input: how long listen waits, quiet, for the last transcript and replies."""


TRANSCRIPT_WAIT_S = 0.5
"""How long an agent's turn waits to be printed for the transcript it answers, when that is not in yet."""


def too_fast(wall_s: float) -> float:
    """The most audio (s) a clocked device can have given after `wall_s` seconds of capture."""
    return wall_s * 1.005 + CLOCK_SLACK_S


class NoDeviceError(RuntimeError):
    """No PortAudio capture device (or not the one asked for)."""


def input_devices() -> list[dict]:
    """PortAudio's devices that have input channels (sounddevice.query_devices entries)."""
    return devices("input")


def describe_devices(devices: list[dict] | None = None) -> str:
    """One line a device: index, name, input channels, default rate; '*' marks the default input."""
    import sounddevice as sd

    devices = input_devices() if devices is None else devices
    try:
        default_in = sd.default.device[0]
    except (TypeError, IndexError):
        default_in = -1
    if default_in is None or default_in < 0:
        try:
            default_in = sd.query_devices(kind="input")["index"]
        except (sd.PortAudioError, ValueError):
            default_in = -1
    lines = []
    for d in devices:
        mark = "*" if d["index"] == default_in else " "
        lines.append(f"{mark} {d['index']:2d}  {d['name']}  ({d['max_input_channels']} in, "
                     f"{d['default_samplerate']:g} Hz)")
    return "\n".join(lines)


def input_device(device: str | int | None = None) -> dict:
    """The capture device's info (sounddevice.query_devices); NoDeviceError, with the input
    devices there are, when there is none or `device` is not one."""
    info, reason = find_device(device, "input")
    if info is None:
        what = "no audio capture device" if device is None else f"no audio capture device {device!r}"
        available = input_devices()
        listed = ("; input devices: " + ", ".join(f"{d['index']} {d['name']!r}" for d in available)
                  if available else "; PortAudio lists no input device")
        raise NoDeviceError(f"{what} ({reason}){listed}; use `showme talk FILE.wav ...` instead")
    return info


def capture_format(info: dict) -> tuple[int, int]:
    """(rate, channels) to open the device with: its default rate, up to MAX_CHANNELS channels."""
    rate = int(round(info.get("default_samplerate") or RATE))
    return rate, max(1, min(MAX_CHANNELS, int(info["max_input_channels"])))


class Downmixer:
    """Interleaved s16 blocks at the device's rate and channels -> 16 kHz mono s16le (streaming soxr, HQ)."""

    def __init__(self, rate: int, channels: int, out_rate: int = RATE) -> None:
        import soxr

        self.rate, self.channels, self.out_rate = rate, channels, out_rate
        self._soxr = None if rate == out_rate else soxr.ResampleStream(rate, out_rate, 1, dtype="float32",
                                                                        quality="HQ")
        self._tail = b""

    def feed(self, raw: bytes, *, last: bool = False) -> bytes:
        """16 kHz mono s16le for the next block (possibly empty; `last` flushes the resampler)."""
        from nlu.audio import to_s16le

        raw = self._tail + raw
        frame = 2 * self.channels
        usable = len(raw) - len(raw) % frame
        raw, self._tail = raw[:usable], raw[usable:]
        x = np.frombuffer(raw, dtype="<i2").astype(np.float32) / 32768.0
        mono = x.reshape(-1, self.channels).mean(axis=1) if self.channels > 1 else x
        if self._soxr is not None:
            mono = self._soxr.resample_chunk(np.ascontiguousarray(mono, dtype=np.float32), last=last)
        return to_s16le(mono)


class _MicStream:
    """The audio protocol on `key`: start, 100 ms chunks, stop."""

    def __init__(self, session: Any, key: str, sid: str, match_timeout_s: float = 10.0) -> None:
        from agent.bus.node import wait_until
        from agent.voice import audio_attachment

        self._attachment = audio_attachment
        self.sid = sid
        from agent.bus.node import RELIABLE

        self.publisher = session.declare_publisher(key, congestion_control=RELIABLE)
        # a start put before the adapter's subscription reached this session would be lost
        wait_until(lambda: self.publisher.matching_status.matching, match_timeout_s, f"a listener on {key}")
        self.seq = self.offset = 0
        self.buf = b""
        self._put(b"", "START")

    def _put(self, pcm: bytes, kind: str) -> None:
        from agent.bus.messages import AudioKind

        self.publisher.put(pcm, attachment=self._attachment(AudioKind[kind], self.seq, self.offset, self.sid,
                                                            source="listen"))

    def push(self, pcm: bytes) -> None:
        self.buf += pcm
        step = 2 * BLOCK
        while len(self.buf) >= step:
            chunk, self.buf = self.buf[:step], self.buf[step:]
            self.seq += 1
            self._put(chunk, "CHUNK")
            self.offset += len(chunk) // 2

    def close(self) -> None:
        if self.buf:
            self.seq += 1
            self._put(self.buf, "CHUNK")
            self.offset += len(self.buf) // 2
            self.buf = b""
        self.seq += 1
        self._put(b"", "STOP")
        self.publisher.undeclare()


def listen(out: IO[str] = sys.stdout, *, device: str | int | None = None, seconds: float | None = None,
           turns: int | None = None, store_path: str | None = None, vosk_model: str | None = None,
           err: IO[str] = sys.stderr, player: Any = None) -> int:
    """Capture and converse until Ctrl-C, `seconds` (wall clock), the agent's `turns`-th turn, or
    the end of the capture stream. 0, or 1 when the capture stream failed.

    `player` (an nlg.playback.Player) speaks the agent's turns; while it speaks the captured
    audio is replaced by silence (half duplex: the agent does not hear itself)."""
    import sounddevice as sd

    from agent.app import open_agent
    from agent.bus.config import loopback_config
    from agent.bus.keys import ANY, Keys
    from agent.bus.messages import AsrTranscript, DialogueTurn
    from agent.bus.node import Inbox
    from agent.client import Client

    info = input_device(device)
    rate, channels = capture_format(info)
    keys = Keys()
    blocks: queue.Queue[bytes] = queue.Queue()
    problems: list[str] = []

    clock = {"t0": time.monotonic(), "frames": 0}  # t0: when the stream was started

    def on_block(data: Any, frames: int, time_info: Any, status: Any) -> None:
        if status:
            problems.append(str(status))
        clock["frames"] += frames
        if clock["frames"] / rate > too_fast(time.monotonic() - clock["t0"]):
            blocks.put(None)  # no microphone gives more audio than time has passed: the input has ended
            raise sd.CallbackStop
        blocks.put(bytes(len(data)) if player is not None and player.speaking.is_set() else bytes(data))

    said = 0
    status = 0
    from agent.voice import TALK_SCENE, scene_line

    with open_agent(loopback_config(), keys, store_path=store_path, with_sim=False, voice=True,
                    vosk_model=vosk_model, speak=False, scene=TALK_SCENE) as app, \
            Client(app.session, keys).conversation() as client, \
            Inbox(app.session, keys.dialogue_turn(ANY)) as agent_turns, \
            Inbox(app.session, keys.asr_transcript(client.sid)) as heard:
        mic = _MicStream(app.session, keys.audio("mic"), client.sid)
        down = Downmixer(rate, channels)
        print(f"listen: {scene_line(TALK_SCENE)}", file=out, flush=True)

        fresh = False  # something heard has been printed since the agent's last turn

        def show() -> int:
            """Print what was heard and the agent's turns; how many lines."""
            nonlocal said, fresh
            mine = [item for item in agent_turns.drain() if item.key.endswith("/" + client.sid)]
            got = heard.drain()
            if mine and not got and not fresh:
                # a reply follows its transcript, but on another key: it can be delivered first
                first = heard.get(TRANSCRIPT_WAIT_S)
                got = [first, *heard.drain()] if first is not None else []
            for item in got:
                t = item.message(AsrTranscript).data
                conf = t.confidence if t.confidence is not None else \
                    (sum(w.conf for w in t.words) / len(t.words) if t.words else 0.0)
                print(f"you: {t.text or '[nothing recognized]'} (confidence {conf:.2f})", file=out, flush=True)
                fresh = True
            for item in mine:
                text = item.message(DialogueTurn).data.text
                print(f"agent: {text}", file=out, flush=True)
                if player is not None and text:
                    player.say(text)
                said += 1
                fresh = False
            return len(got) + len(mine)

        deadline = None if seconds is None else time.monotonic() + seconds
        ended = False
        try:
            stream = sd.RawInputStream(samplerate=rate, channels=channels, dtype="int16", blocksize=rate // 10,
                                       device=info["index"], callback=on_block)
            clock["t0"] = time.monotonic()
            with stream:
                print(f"listening on {info['name']} ({rate} Hz, {channels} channel{'s' if channels > 1 else ''}, "
                      f"resampled to {RATE} Hz mono; Ctrl-C to stop)", file=err, flush=True)
                while deadline is None or time.monotonic() < deadline:
                    try:
                        block = blocks.get(timeout=0.1)
                    except queue.Empty:
                        if not stream.active:
                            print("showme listen: the capture stream stopped", file=err, flush=True)
                            status = 1
                            break
                    else:
                        if block is None:
                            ended = True
                            audio_s, wall_s = clock["frames"] / rate, time.monotonic() - clock["t0"]
                            print(f"showme listen: end of input: {info['name']} gave {audio_s:.1f} s of audio in "
                                  f"{wall_s:.1f} s (a device without a clock, such as an ALSA file PCM past the "
                                  "end of its input)", file=err, flush=True)
                            break
                        mic.push(down.feed(block))
                    show()
                    if turns is not None and said >= turns:
                        break
        except KeyboardInterrupt:
            pass
        except sd.PortAudioError as exc:
            print(f"showme listen: capture failed on {info['name']}: {exc}", file=err, flush=True)
            status = 1
        while True:
            try:
                block = blocks.get_nowait()
            except queue.Empty:
                break
            if block is not None:
                mic.push(down.feed(block))
        mic.push(down.feed(b"", last=True))
        mic.close()
        show()
        if ended:  # the last words may still be in recognition: their transcript and the agent's reply
            quiet_until = time.monotonic() + LINGER_S
            while time.monotonic() < quiet_until and (turns is None or said < turns):
                time.sleep(0.05)
                if show():
                    quiet_until = time.monotonic() + LINGER_S
        if player is not None:
            player.wait(60.0)  # the last reply is heard out
    if problems:
        print(f"showme listen: {len(problems)} capture block(s) flagged by PortAudio ({problems[0]})", file=err,
              flush=True)
    return status


EPILOG = ("The device is opened at its own default rate (as --list-devices shows) with up to 2 channels; "
          "the audio is mixed down and resampled (soxr) to 16 kHz mono. listen stops at Ctrl-C, after "
          "--seconds, after the agent's --turns-th turn, or at the end of input: a device that gives more "
          "audio than time has passed (an ALSA file PCM whose infile has ended) is taken to have ended, and "
          f"what was said until then is still answered ({LINGER_S:g} s of quiet). See docs/speech.md.")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.epilog = EPILOG
    parser.add_argument("--device", metavar="NAME|INDEX",
                        help="PortAudio input device: its index or (part of) its name, as --list-devices shows "
                             "(default: the default input)")
    parser.add_argument("--list-devices", action="store_true", help="list the input devices and exit")
    parser.add_argument("--seconds", type=float, help="stop after this many seconds (default: at Ctrl-C)")
    parser.add_argument("--turns", type=int, metavar="N",
                        help="stop after the agent's N-th turn (its confirmation questions count)")
    parser.add_argument("--store", metavar="FILE", default=None, help="concept store of the embedded agent")
    parser.add_argument("--vosk-model", metavar="DIR", help="Vosk model directory")
    parser.add_argument("--output-device", metavar="NAME|INDEX",
                        help="PortAudio output device for the agent's spoken replies (default: the default output)")
    parser.add_argument("--no-speak", action="store_true", help="print the agent's replies only, do not speak them")


def run(args: argparse.Namespace) -> int:
    from agent.cli import UsageError

    if args.seconds is not None and args.seconds <= 0:
        raise UsageError(f"--seconds must be > 0, got {args.seconds:g}")
    if args.turns is not None and args.turns < 1:
        raise UsageError(f"--turns must be >= 1, got {args.turns}")
    if args.list_devices:
        listed = describe_devices()
        if not listed:
            raise UsageError("PortAudio lists no input device")
        print(listed, flush=True)
        return 0
    device = parse_device(args.device)
    try:
        input_device(device)
    except NoDeviceError as err:
        raise UsageError(str(err)) from None
    player = contextlib.nullcontext(None)
    if not args.no_speak:
        from nlg.playback import NoOutputDevice, Player, output_device

        out_device = parse_device(args.output_device)
        try:
            output_device(out_device)
        except NoOutputDevice as err:
            if args.output_device:
                raise UsageError(str(err)) from None
            print(f"showme listen: {err}: the replies are printed only", file=sys.stderr, flush=True)
        else:
            def said_so(message: str) -> None:
                print(f"showme listen: speech output stopped ({message}); replies are printed only", file=sys.stderr,
                      flush=True)

            player = Player(out_device, on_error=said_so)
    with player as speaker:
        return listen(sys.stdout, device=device, seconds=args.seconds, turns=args.turns, store_path=args.store,
                      vosk_model=args.vosk_model, player=speaker)
