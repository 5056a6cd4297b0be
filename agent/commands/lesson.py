"""`showme lesson`: the paper's learning scenario with no person present.

A scripted teacher shows one real demonstration of an action (../shared/data/real_demos),
the learner mines its patterns and asks its questions, the teacher answers truthfully
(from the other recordings of the same action), and the learned concept is written out
with the transcript and a picture of the demonstration.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import IO

from agent import realdata
from agent.cli import UsageError
from agent.core.concepts import DemoError
from agent.core.learner import finish, recognize, start_lesson
from agent.teacher import TruthfulTeacher
from nlg.questions import names_for, question, statement

HELP = "run the paper's learning scenario end to end with a scripted teacher; write transcript, concept, picture"

ACTION_WORDS = {"SlideAround": "around", "SlideToward": "toward", "SlideAway": "away from",
                "SlideNext": "next to", "SlidePast": "past"}


def add_arguments(p) -> None:
    p.add_argument("--demo", default="SlideAround:Session1:0",
                   help="the demonstration shown, Action:Session:index (default %(default)s)")
    p.add_argument("--data", default=None, help="the real-demos CSV (default ../shared/data/real_demos/slide_demos_dev.csv)")
    p.add_argument("--out", default="out/lesson", help="folder for transcript, concept and picture (default %(default)s)")


def lesson(selector: str, data: str | None, out_dir: str, out: IO[str] = sys.stdout) -> int:
    try:
        demos = realdata.load(data)
        (shown,) = realdata.select(demos, selector) if selector.count(":") == 2 else (None,)
    except (DemoError, FileNotFoundError, ValueError) as err:
        raise UsageError(str(err)) from None
    if shown is None:
        raise UsageError(f"--demo must name one demonstration as Action:Session:index, got {selector!r}")
    word = ACTION_WORDS.get(shown.action, shown.action.lower())
    others = [d.demo for d in demos if d.action == shown.action and d is not shown]
    roles = ("theme", "landmark")
    teacher = TruthfulTeacher.from_demos(others, roles)
    names = names_for(shown.demo.binding)
    theme, landmark = names["theme"], names["landmark"]
    lines = [f"Human: Can you move {theme} {word} {landmark}?",
             f"Robot: Can you show me what \"{word}\" means?",
             f"Human: Yes. [demonstrates {shown.selector}: {shown.demo.n_frames} frames, "
             f"{shown.demo.t[-1]:.1f} s]"]
    lesson_ = start_lesson([shown.demo], roles)
    q = lesson_.queue
    while (m := q.peek()) is not None:
        verdict = teacher(m.pattern)
        lines.append(f"Robot: {question(m.pattern, names)}")
        lines.append(f"Human: {'Yes' if verdict else 'No'}.")
        q.answer(m.pattern, verdict)
    concept = finish(lesson_, word, provenance={"demo": shown.demo.source, "teacher": "truthful: other demos of "
                                                + shown.action})
    lines.append(f"Robot: OK. I have learned what \"{word}\" means: "
                 + "; ".join(statement(p, names) for p in concept.confirmed) + ".")
    hits = {}
    for d in demos:
        if d is shown:
            continue
        hits.setdefault(d.action, []).append(recognize(concept, d.demo).is_instance)
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "transcript.txt").write_text("\n".join(lines) + "\n")
    (folder / "concept.json").write_text(json.dumps(concept.to_json(), indent=1) + "\n")
    summary = {a: round(sum(v) / len(v), 2) for a, v in sorted(hits.items())}
    picture = folder / "demonstration.png"
    try:
        from sim.render import render_png

        render_png(picture, shown.demo, title=f"{shown.selector}: a demonstration of \"{word}\"")
    except Exception as err:  # a picture is a courtesy: the lesson stands without it
        print(f"showme lesson: no picture: {err}", file=sys.stderr)
        picture = None
    out.write("\n".join(lines) + "\n")
    out.write(f"\nRecognised as \"{word}\" (fraction of the other recordings of each action): "
              + ", ".join(f"{a} {v}" for a, v in summary.items()) + "\n")
    out.write(f"Wrote {folder / 'transcript.txt'}, {folder / 'concept.json'}"
              + (f", {picture}" if picture else "") + "\n")
    return 0


def run(args) -> int:
    return lesson(args.demo, args.data, args.out)
