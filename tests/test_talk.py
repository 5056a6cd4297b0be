"""The paper's dialogue by voice (Vosk -> grammar -> confirmation gate -> session -> pybullet), and `showme talk`."""

import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

from agent.commands.talk import talk
from agent.core import synthetic
from agent.dialogue import State
from nlu.audio import decode, load_pcm16k
from nlu.grammar import Grammars
from nlu.listen import ConfirmGate, Heard, Listener
from paper import paper_group

SHOWME = str(Path(sys.executable).with_name("showme"))
REQUEST = "can you move the red block around the green block"


def spoken(listener, gate, session, pcm):
    """One spoken turn through the front end: the agent's texts in reply (its own question or the session's)."""
    listener.expect(gate.expects or session.expects.value)
    events = [e for i in range(0, len(pcm), 3200) for e in listener.push(pcm[i:i + 3200])] + listener.flush()
    texts = []
    for heard in (e for e in events if isinstance(e, Heard)):
        result = gate.hear(heard)
        if result.forward is not None:
            texts += session.handle_text(result.forward.text).texts
        else:
            texts.append(result.say)
    return texts


@pytest.mark.parametrize("request_voice, answer_voice, noise", [
    (("piper", 1.0), ("piper", 1.0), None),
    (("piper", 1.25), ("piper", 1.25), 0.05),
    (("espeak:en-us", 1.0), ("espeak:en-us", 1.3), None),
    (("espeak:en-us", 1.0), ("espeak:en-us", 1.3), 0.05),
], ids=["piper-clean", "piper-fast-noisy", "espeak-clean", "espeak-fast-noisy"])
def test_talk_paper_dialogue_by_voice(vosk_recognizer, utterance_wav, make_session, performer, store,
                                      request_voice, answer_voice, noise):
    listener = Listener(vosk_recognizer, Grammars(vosk_recognizer.missing_words))
    gate, session = ConfirmGate(), make_session(performer=performer)
    wav = lambda text, voice: load_pcm16k(utterance_wav(text, *voice, noise=noise))  # noqa: E731
    said = spoken(listener, gate, session, wav(REQUEST, request_voice))
    if said[0].startswith("Did you say"):  # a doubtful request is confirmed, never acted on
        said = spoken(listener, gate, session, wav("yes", answer_voice))
    assert said == ["Can you show me what around means?"]
    asked = session.handle_demo(synthetic.around(clockwise=True, wobble=0.25)).texts
    assert asked == [paper_group()]  # the paper's four questions at once
    said = spoken(listener, gate, session, wav("yes", answer_voice))
    if said[0].startswith("Did you say"):
        said = spoken(listener, gate, session, wav("yes", answer_voice))
    assert session.state is State.VERIFYING and said[-1] != paper_group()
    assert {m.pattern.key for m in session.lesson.queue.confirmed} >= {"always mos(landmark) = s",
                                                                        "step qtc_c3(theme,landmark) ="}
    said = spoken(listener, gate, session, wav("that's enough questions", answer_voice))
    assert "OK. Let me slide the red block around the green block." in said
    assert said[-1].startswith("Done") and session.state is State.IDLE  # performed in pybullet, checked
    assert "around" in store.names()


def test_talk_command_end_to_end(tmp_path, utterance_wav):
    demo = tmp_path / "around.json"
    # a circle whose second question is a grouped one too, for the "no" and "which part" turns
    # (what follows the paper's four depends on the circle's shape: at wobble 0.25 it is one question)
    demo.write_text(json.dumps(synthetic.around(clockwise=True, wobble=0.2).to_json()))
    bad = tmp_path / "bad.wav"
    bad.write_text("not audio")
    turns = [utterance_wav(REQUEST), demo, bad, utterance_wav("yes"), utterance_wav("no"),
             utterance_wav("the second", "espeak:en-gb"), utterance_wav("that's enough questions")]
    out = io.StringIO()
    # the performance plans on a concept with one confirmed pattern: 20-30 s on the shared machine under load
    rc = talk([str(t) for t in turns], out, out_dir=tmp_path / "out", store_path=tmp_path / "c.db", timeout_s=240)
    lines = out.getvalue().splitlines()
    assert rc == 1  # one turn could not be used
    assert lines.pop(0) == "talk: On the table: a red, a green, a blue, a yellow, an orange and a purple block."
    assert lines[0].startswith(f"you: {REQUEST} (confidence ")
    assert lines[1] == "agent: Can you show me what around means?  [agent-01.wav]"
    assert lines[2] == f"you: [demonstrates: {demo}]"
    assert lines[3] == f"agent: {paper_group()}  [agent-02.wav]"
    assert lines[4].startswith(f"talk: {bad}: not a readable audio file")
    assert lines[5].startswith("you: yes (confidence") and lines[6].startswith("agent: So around means:")
    assert lines[6].endswith("Is that right?  [agent-03.wav]") and paper_group() not in lines[6]
    assert lines[7].startswith("you: no (confidence") and lines[8].startswith("agent: Which part is wrong?")
    # heard with the grammar of the parts (nlu.grammar.which_sentences), not as a request
    second = lines[8].split("2: ", 1)[1].split(";", 1)[0].split(". Say", 1)[0]
    assert lines[9].startswith("you: the second (confidence") and lines[10].startswith("agent: I see: ")
    assert " ".join(second.split()[-5:]) in lines[10] and " not " in lines[10]  # the second part, negated
    assert any(line.startswith("agent: OK. Let me slide the red block around the green block.") for line in lines)
    wavs = sorted((tmp_path / "out").glob("agent-*.wav"))
    assert len(wavs) == sum(line.startswith("agent: ") for line in lines)
    assert all(decode(w).duration_s > 0.3 for w in wavs)
    assert (tmp_path / "out" / "transcript.txt").read_text().splitlines() == lines


def test_talk_a_block_that_is_not_there_leaves_the_dialogue_usable(tmp_path, utterance_wav):
    turns = [utterance_wav("move the white block around the green block"), utterance_wav(REQUEST)]
    out = io.StringIO()
    rc = talk([str(t) for t in turns], out, out_dir=None, store_path=tmp_path / "c.db", speak=False, perform=False)
    lines = out.getvalue().splitlines()
    assert rc == 0 and lines[0].startswith("talk: On the table: a red, a green, a blue")
    said = [line for line in lines if line.startswith("agent: ")]
    assert said[0].startswith("agent: I don't see a white block. I see a red, a green, a blue, a yellow, an orange "
                              "and a purple block"), lines
    assert said[-1] == "agent: Can you show me what around means?", lines


def test_talk_turns_whose_files_are_missing_are_said_before_the_agent_starts(tmp_path):
    out = io.StringIO()
    rc = talk([str(tmp_path / "gone.wav"), str(tmp_path / "demo.json")], out, out_dir=None,
              store_path=tmp_path / "c.db", speak=False, perform=False)
    # nothing was usable: the agent (and its Vosk model) never started, so no scene line
    assert rc == 1
    assert out.getvalue().splitlines() == [f"talk: {tmp_path / 'gone.wav'}: no such file",
                                           f"talk: {tmp_path / 'demo.json'}: no such file"]


def test_talk_installed_script_usage_error(tmp_path):
    done = subprocess.run([SHOWME, "talk", "--timeout", "0", "x.wav"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr.strip() == "showme talk: --timeout must be > 0 seconds, got 0.0"


def test_talk_listen_without_capture_device_exits_2(tmp_path):
    done = subprocess.run([SHOWME, "listen", "--device", "nosuchdevice", "--seconds", "1"], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith("showme listen: no audio capture device")
