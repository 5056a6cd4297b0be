"""`showme listen`: talk to the agent through the microphone (sounddevice / PortAudio), against the embedded stack.

The capture stream (16 kHz mono s16, 100 ms blocks) is published on ``audio/mic`` with the audio
protocol, exactly as a remote microphone client would; the speech adapter (agent/voice.py)
does the rest. Agent turns are printed and, when an output device exists, played. Without a
capture device it says so and exits with status 2.
"""

from __future__ import annotations

import argparse
import queue
import sys
import time
from typing import IO

HELP = "talk to the agent through the microphone (needs a capture device)"

BLOCK = 1600
"""Samples per captured block (100 ms at 16 kHz)."""


class NoDeviceError(RuntimeError):
    """No PortAudio capture device."""


def input_device(device: str | int | None = None) -> dict:
    """The capture device's info (sounddevice.query_devices); NoDeviceError when there is none."""
    import sounddevice as sd

    try:
        info = sd.query_devices(device, kind="input") if device is None else sd.query_devices(device)
    except (sd.PortAudioError, ValueError) as err:
        raise NoDeviceError(f"no audio capture device ({err}); use `showme talk FILE.wav ...` instead") from None
    if not info or info.get("max_input_channels", 0) < 1:
        raise NoDeviceError(f"device {device!r} has no input channels; use `showme talk FILE.wav ...` instead")
    return info


def listen(out: IO[str] = sys.stdout, *, device: str | int | None = None, seconds: float | None = None,
           store_path: str | None = None, vosk_model: str | None = None) -> int:
    """Capture and converse until `seconds` have passed (None: until Ctrl-C)."""
    import sounddevice as sd

    from agent.app import open_agent
    from agent.bus.config import loopback_config
    from agent.bus.keys import ANY, Keys
    from agent.bus.messages import AudioKind, DialogueTurn
    from agent.bus.node import Inbox
    from agent.commands.chat import DialogueClient
    from agent.voice import audio_attachment

    info = input_device(device)
    keys = Keys()
    blocks: queue.Queue[bytes] = queue.Queue()
    with open_agent(loopback_config(), keys, store_path=store_path, with_sim=False, voice=True,
                    vosk_model=vosk_model, speak=False) as app, \
            DialogueClient(app.session, keys) as client, Inbox(app.session, keys.dialogue_turn(ANY)) as turns:
        key, sid = keys.audio("mic"), client.sid
        seq, offset = 0, 0
        app.session.put(key, b"", attachment=audio_attachment(AudioKind.START, seq, 0, sid))
        print(f"listening on {info['name']} (Ctrl-C to stop)", file=sys.stderr, flush=True)
        deadline = None if seconds is None else time.monotonic() + seconds
        with sd.RawInputStream(samplerate=16000, channels=1, dtype="int16", blocksize=BLOCK,
                               device=device, callback=lambda data, *_: blocks.put(bytes(data))):
            try:
                while deadline is None or time.monotonic() < deadline:
                    try:
                        pcm = blocks.get(timeout=0.1)
                    except queue.Empty:
                        pcm = b""
                    if pcm:
                        seq += 1
                        app.session.put(key, pcm, attachment=audio_attachment(AudioKind.CHUNK, seq, offset, sid))
                        offset += len(pcm) // 2
                    for item in turns.drain():
                        if item.key.endswith("/" + sid):
                            print(f"agent: {item.message(DialogueTurn).data.text}", file=out, flush=True)
            except KeyboardInterrupt:
                pass
        app.session.put(key, b"", attachment=audio_attachment(AudioKind.STOP, seq + 1, offset, sid))
    return 0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--device", help="PortAudio input device name or index (default: the default input)")
    parser.add_argument("--seconds", type=float, help="stop after this many seconds (default: at Ctrl-C)")
    parser.add_argument("--store", metavar="FILE", default=None, help="concept store of the embedded agent")
    parser.add_argument("--vosk-model", metavar="DIR", help="Vosk model directory")


def run(args: argparse.Namespace) -> int:
    from agent.cli import UsageError

    device = int(args.device) if args.device is not None and args.device.isdigit() else args.device
    try:
        input_device(device)
    except NoDeviceError as err:
        raise UsageError(str(err)) from None
    return listen(sys.stdout, device=device, seconds=args.seconds, store_path=args.store, vosk_model=args.vosk_model)
