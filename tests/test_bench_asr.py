"""bench/asr.py itself: one utterance that crashes the Vosk child is a failed row, and the run goes on."""

import importlib.util
import os
import signal
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def bench_asr():
    spec = importlib.util.spec_from_file_location("bench_asr_under_test", ROOT / "bench" / "asr.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_bench_asr_goes_on_after_the_recognizer_crashes(bench_asr, utterance_wav, tmp_path, monkeypatch, capsys):
    import speechgen

    from nlu.asr import Recognizer
    from nlu.parse import Parser

    texts = ["move the red block around the green block", "yes it does", "push the blue block toward the red block"]
    items = []
    for i, text in enumerate(texts):
        wav = utterance_wav(text, "piper")
        (tmp_path / wav.name).write_bytes(wav.read_bytes())
        kind, expects = ("answer", "yes_no") if i == 1 else ("request", "utterance")
        items.append(speechgen.Item(file=wav.name, text=text, kind=kind, expects=expects, part="tuning",
                                    family="piper", voice="piper", condition="clean"))
    real_feed = Recognizer.feed
    feeds = {"n": 0, "killed": None}

    def feed(self, chunk):
        # the real child, killed for real in the middle of the second utterance (as a starved or
        # crashed child dies): the next feed finds it dead and raises AsrCrashed
        feeds["n"] += 1
        if feeds["killed"] is None and feeds["n"] > 1 and feeds.get("second"):
            feeds["killed"] = self.child_pid
            os.kill(self.child_pid, signal.SIGKILL)
        return real_feed(self, chunk)

    import nlu.audio

    real_load = nlu.audio.load_pcm16k
    loads = {"n": 0}

    def load(path, *a, **k):
        loads["n"] += 1
        feeds["second"] = loads["n"] == 2
        return real_load(path, *a, **k)

    monkeypatch.setattr(Recognizer, "feed", feed)
    monkeypatch.setattr(nlu.audio, "load_pcm16k", load)
    with Parser() as parser:
        rows, _ = bench_asr.decode_all(items, tmp_path, parser.parse)
    assert feeds["killed"] is not None
    assert len(rows) == 3
    assert rows[1].get("crashed") and not rows[1]["ok"] and rows[1]["hyp"] == ""
    assert rows[1]["err"] == (3, 3)
    assert rows[0]["ok"] and rows[2]["ok"], [(r["text"], r["hyp"]) for r in rows]
    out = capsys.readouterr().out
    assert "the recognizer failed" in out and items[1].file in out
    figures = bench_asr.report(rows, "tuning")
    assert figures["request_meaning"] == 1.0 and figures["answer_meaning"] == 0.0
    assert "the recognizer crashed: 1" in capsys.readouterr().out


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-q"]))
