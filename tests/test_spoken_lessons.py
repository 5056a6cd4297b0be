"""Whole spoken lessons by nine held-out voices in noise, through the running agent: request, demonstration,
truthful spoken answers (a "Which block do you mean?" answered by naming the block), then a performance in
pybullet that an independent check accepts (issue 10: at least eight different voices; see the test).

The audio is made once per test session (tests/speechgen.py, held-out voice settings the decoder was
not tuned on: one per espeak-ng accent and piper, each in its own noise) and kept in a temp dir.
"""

import tempfile
from pathlib import Path

import numpy as np
import pytest
import speechgen

N_VOICES = 9
"""One held-out voice of each family (piper and every English espeak-ng accent), each in its own noise."""


def goes_around(ex) -> bool:
    """Independent of the learner: the red block sweeps at least 200 degrees one way round the green
    block, which stays where it was."""
    a, b = ex.objects.index("red"), ex.objects.index("green")
    rel = ex.pos[:, a] - ex.pos[:, b]
    ang = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
    steps = np.diff(ang)
    one_way = np.all(steps <= 0.02) or np.all(steps >= -0.02)
    still = np.linalg.norm(ex.pos[-1, b] - ex.pos[0, b]) < 0.5 * ex.block_size
    return bool(abs(ang[-1] - ang[0]) >= 1.1 * np.pi and one_way and still)


@pytest.fixture(scope="module")
def lesson_audio(tmp_path_factory):
    d = tmp_path_factory.mktemp("lessons")
    return d, [(v, c, speechgen.lesson_wavs(d, v, c)) for v, c in speechgen.lesson_voices(N_VOICES)]


@pytest.mark.slow
def test_spoken_lessons_by_at_least_eight_of_nine_voices_in_noise_end_performed_and_checked(lesson_audio):
    import zenoh

    from agent.app import open_agent
    from agent.bus.config import free_port, loopback_config
    from agent.commands.talk import SpokenDialogue
    from agent.core import synthetic
    from agent.teacher import TruthfulTeacher
    from agent.voice import TALK_SCENE

    d, lesson_audio = lesson_audio
    assert len({v.family for v, _, _ in lesson_audio}) == N_VOICES  # nine accents (families), not nine speeds
    rng = np.random.default_rng(7)
    witnesses = [synthetic.around(clockwise=True, wobble=0.25, radius=r, rng=rng) for r in (0.08, 0.1, 0.12)]
    teacher = TruthfulTeacher.from_demos(witnesses, ("theme", "landmark"))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        ep = f"tcp/127.0.0.1:{free_port()}"
        with open_agent(loopback_config(listen=[ep]), store_path=Path(tmp) / "c.db", with_sim=False, perform=True,
                        instance="lessons", voice=True, speak=False, scene=TALK_SCENE) as app, \
                zenoh.open(loopback_config(connect=[ep])) as session:
            for k, (voice, cond, wavs) in enumerate(lesson_audio):
                with SpokenDialogue(session, app.keys, timeout_s=120, speak=False, stream_id=f"l{k}") as talk:
                    row = speechgen.spoken_lesson(
                        talk, app.performer, wavs, synthetic.around(clockwise=True, wobble=0.25), teacher, goes_around,
                        say=lambda text, v=voice, c=cond: speechgen.lesson_wav(d, v, c, text))
                    talk.client.say("forget around")
                rows.append((voice.label, cond, row))
                print(voice.label, cond, {k: v for k, v in row.items() if k != "reply_s"})
    failed = [(v, c, r["why"] or "check failed") for v, c, r in rows if not (r["performed"] and r["checked"])]
    # Issue 10 asks for at least eight different voices. The teacher answers what the agent says it heard, as a
    # person would: "Did you say: X?" yes when X means the request, else no and what was wrong ("no, I said around
    # the green block", "no, I said the red block"), or the request again when more was wrong; "Can you show me
    # what along means?" likewise; the agent puts the request right (nlu.correct). When one word keeps being
    # misheard the agent asks about it alone ("Sorry, I keep mishearing one word: move the red block ... the green
    # block. Did you say around or below?", nlu.slot) and the teacher says the word, in the same voice and noise.
    # Measured (2026-12-18 midday): eight of these nine (five of the first eight before the question about one
    # word). en-029 in babble needs two such questions (the path, then "violet or red?"); en-gb-x-gbcwmd in pink
    # noise is put right by "Did you say: ... around ...?" ("along" is known to be heard for "around"); en-us-nyc
    # gets there by saying the request again. en-us in babble noise still fails at the request: none of its
    # hearings names both a block and a path ("move the violet block block", "move the leftward around the green
    # one"), and its "no, I said the red block" is heard "ya". A "Which block do you mean?" is answered by naming
    # the block. What is guarded: at least eight different voices end performed and checked (at most one of the
    # nine fails), and a lesson whose request was understood always ends performed and checked.
    said = "\n".join(f"{v} in {c}: {why}" for v, c, why in failed)
    assert len(failed) <= 1, said
    assert all(why.startswith("request:") for _, _, why in failed), said
    assert all(r["answers"] >= 1 for _, _, r in rows if not r["why"].startswith("request:"))
