"""The README's main job: the paper's scenario over zenoh with a scripted user."""

from __future__ import annotations

import io
import json

from agent.commands.lesson import lesson
from agent.core.concepts import Concept


import pytest


@pytest.mark.parametrize("voice", [True, False])
def test_lesson_runs_the_papers_scenario_end_to_end(tmp_path, voice):
    out = io.StringIO()
    code = lesson("SlideAround:Session1:0", None, str(tmp_path), speed=8.0, seed=0, out=out, voice=voice)
    text = (tmp_path / "transcript.txt").read_text()
    assert "Human: Can you move the red block around the green block?" in text
    assert 'Robot: Can you show me what "around" means?' in text or "Can you show me what around means?" in text
    lines = text.splitlines()
    questions = [line for line in lines if line.startswith("Robot: ") and line.endswith("?")][1:]
    # the paper's first questions at once (the truthful user names a wrong part, if any)
    assert questions[0].startswith("Robot: So around means: the green block is always stationary, and the red block ")
    assert len(questions) <= 6, questions
    assert "Robot: OK. Let me slide the red block around the green block." in text
    concept = Concept.from_json(json.loads((tmp_path / "concept.json").read_text()))
    assert "always mos(landmark) = s" in {p.key for p in concept.confirmed} and len(concept.confirmed) >= 3
    assert code == 0, text
    assert "Done: I slid the red block around the green block." in text
    assert (tmp_path / "performance.png").stat().st_size > 10_000
    if voice:  # the user spoke: Vosk heard the request, and the agent's replies were spoken
        heard = text.splitlines()[-1]
        assert heard.startswith("What the agent heard (Vosk): ")
        assert {"red", "green", "block"} <= set(heard.split("|")[0].split()), heard
        assert len(list((tmp_path / "speech").glob("agent-*.wav"))) >= 5


def test_lesson_of_a_two_word_action_writes_its_concept(tmp_path):
    """"next to" is stored as next_to: the lesson still finds and writes it, and exits 0."""
    out = io.StringIO()
    code = lesson("SlideNext:Session2:1", None, str(tmp_path), speed=8.0, seed=11, out=out, voice=False)
    text = (tmp_path / "transcript.txt").read_text()
    concept = Concept.from_json(json.loads((tmp_path / "concept.json").read_text()))
    assert concept.name == "next_to" and concept.confirmed, concept
    assert code == 0 and "Done: I slid the red block next to the green block." in text, text
