"""Typed lessons with and without saying where the demonstration begins (issue 9, typed path).

From the chat's default scene every typed lesson used to include the approach: the red block
starts 8.5 blocks from the blue one, so a lesson about the blue block was asked whether the red
block "ends up closer ... than it started" (an artefact of the way in), "next to ..., now 4
blocks farther from it" began with an approach, and around's sweep was partly the approach. A
person can now say first where it begins ("it starts to the north of the blue block", nlu/parse.py
`Move.setup`): the block is put there and the recording starts from there.

Each pair below is the same action typed two ways: `approach` (the moves from where the block
stands, as before) and `setup` (the same moves after a setup line, or the first move said as the
setup). Both go through the real dialogue (agent.session.Session, real spaCy, the shipped question
policy) and are answered by bench/typed.py's two teachers (`yes`, and `real`: the truthful teacher
of the real recordings of the action); then bench/typed.py's `run_lesson` asks the concept of OTHER
blocks (`chat`: in the session's rearranged scene; `scenes`: sim.scene.task_scene), judged by
bench/perform.py's independent checkers. Printed per action, variant and teacher: the questions
asked (median, and each lesson's count), how many were about the distance between the start and the
end ("... closer/farther ... than it started"), whether the typed demonstration itself passes the
checker, and success of the performances.

    .venv/bin/python bench/typed_setup.py [--scenes 2] [--teachers yes,real] [--actions around,...]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import re
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agent import realdata  # noqa: E402
from agent.app import CHAT_SCENE  # noqa: E402
from agent.dialogue import State  # noqa: E402
from agent.session import Session  # noqa: E402
from agent.store import ConceptStore  # noqa: E402
from agent.teacher import TruthfulTeacher  # noqa: E402
from sim.scene import scene_from_json  # noqa: E402
from sim.world import World  # noqa: E402


def _bench(name: str):
    spec = importlib.util.spec_from_file_location(f"bench_{name}", Path(__file__).resolve().parent / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


BT = _bench("typed")
SEED0 = 200_000
"""Scene seeds of this bench (bench/typed.py's tuning seeds start at 0, its held-out ones at 100000)."""

# (action, request, moves from where the block stands, the same lesson with where it begins said first)
PAIRS = (
    ("around", "move the red block around the blue block",
     ("it moves to the north of the blue block", "now to its west", "now to its south", "now to its east"),
     ("it starts to the north of the blue block", "now to its west", "now to its south", "now to its east")),
    ("around", "move the red block around the green block",
     ("move the red block to the east of the green block", "now to its north", "now to its west", "now to its south"),
     ("first put the red block to the east of the green block", "now to its north", "now to its west",
      "now to its south")),
    ("toward", "push the red block toward the blue one",
     ("move the red block to the west of the blue block", "move the red block next to the blue block"),
     ("first put the red block 5 blocks west of the blue block", "now next to the blue block")),
    ("toward", "push the blue one toward the green one",
     ("move it 2 blocks to the left", "now 2 blocks down"),
     ("it starts 5 blocks east of the green block", "now 3 blocks closer to the green block")),
    ("away", "shove the red block away from the green block",
     ("push it 4 blocks down",),
     ("it starts next to the green block", "push it 4 blocks down")),
    ("away", "push the red block away from the blue block",
     ("move it next to the blue block", "now 4 blocks farther from it"),
     ("start with it next to the blue block", "now 4 blocks farther from it")),
    ("next", "put the red block next to the blue block",
     ("move it next to the blue block",),
     ("it starts 4 blocks west of the blue block", "now next to the blue block")),
    ("next", "move the blue block next to the green block",
     ("move it to the east of the green block", "now next to the green block"),
     ("it starts to the east of the green block", "now next to the green block")),
    ("past", "move the red block past the blue block",
     ("move it 3 blocks south of the blue block", "now 6 blocks up"),
     ("first put it 3 blocks south of the blue block", "now 6 blocks up")),
    ("past", "slide the red block past the green block",
     ("move it 2 blocks to the right", "now 6 blocks up"),
     ("first move it 2 blocks to the right", "now 6 blocks up")),
)

_START_END = re.compile(r"(closer|farther|nearer)[^.?]*than it start", re.IGNORECASE)
"""A question part about the distance at the end against the start ('ends up closer to the blue
block than it started'): what the approach put into the lessons."""


def _load() -> str:
    return "load {:.1f}/{:.1f}/{:.1f}".format(*os.getloadavg())


def lesson_questions(parser, lines, teacher):
    """Type the lesson and answer it: (questions asked, how many of them were about the distance at
    the end against the start, the session's demonstration) or None when no questions came."""
    with tempfile.TemporaryDirectory() as tmp, ConceptStore(Path(tmp) / "c.db") as store:
        session = Session("q", parse=parser.parse, store=store, scene=scene_from_json(CHAT_SCENE),
                          rng=np.random.default_rng(0))
        reply = None
        for line in lines:
            reply = session.handle_text(line)
        asked = start_end = 0
        while session.state is State.VERIFYING and asked < 20:
            text = reply.texts[-1]
            asked += 1
            start_end += bool(_START_END.search(text))
            reply = session.handle_text("yes" if teacher is None else teacher.reply(reply.acts[-1].question))
        return asked, start_end, session.last_demo


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=2, help="performances of each kind per lesson and teacher")
    ap.add_argument("--teachers", default="yes,real")
    ap.add_argument("--actions", default=",".join(BT.ACTION))
    args = ap.parse_args()
    from nlu.parse import Parser

    demos = realdata.load()
    print(f"bench/typed_setup.py, {_load()} at start, {os.cpu_count()} cores", flush=True)
    print(f"{'action':<7} {'variant':<9} {'teacher':<7} {'asked':>5} {'each':<12} {'start/end':>9} {'shown ok':>8} "
          f"{'chat':>9} {'scenes':>9}", flush=True)
    totals: dict[tuple[str, str], list] = {}
    with Parser() as parser, World() as world:
        for action in args.actions.split(","):
            check = BT.BP.CHECKS[BT.ACTION[action]]
            for teacher_name in args.teachers.split(","):
                for variant in ("approach", "setup"):
                    asked_each, start_end, shown, rows = [], 0, 0, []
                    n_lessons = 0
                    for k, (act, request, plain, setup) in enumerate(PAIRS):
                        if act != action:
                            continue
                        n_lessons += 1
                        teacher = None if teacher_name == "yes" else TruthfulTeacher.from_demos(
                            [d.demo for d in realdata.select(demos, BT.ACTION[action])], BT.TL)
                        lines = (request, *(plain if variant == "approach" else setup), "done")
                        got = lesson_questions(parser, lines, teacher)
                        if got[2] is None:
                            print(f"    LESSON FAILED {lines!r}", flush=True)
                            continue
                        asked, se, demo = got
                        asked_each.append(asked)
                        start_end += se
                        ia, ib = demo.objects.index(demo.binding["theme"]), demo.objects.index(demo.binding["landmark"])
                        shown += bool(check(demo.pos, ia, ib, demo.block_size))
                        if teacher is not None:  # the same answers again for the performances
                            teacher = TruthfulTeacher.from_demos(
                                [d.demo for d in realdata.select(demos, BT.ACTION[action])], BT.TL)
                        seeds = [SEED0 + 1000 * k + j for j in range(args.scenes)]
                        rows += BT.run_lesson(world, parser, action, lines, teacher_name, teacher, seeds, False)
                    chat = [r for r in rows if r["kind"] == "chat"]
                    scenes = [r for r in rows if r["kind"] == "scenes"]
                    totals.setdefault((variant, teacher_name), []).append((asked_each, start_end, chat, scenes))

                    def rate(rs):
                        return f"{sum(r['good'] for r in rs)}/{len(rs)}"

                    print(f"{action:<7} {variant:<9} {teacher_name:<7} {np.median(asked_each):5.1f} "
                          f"{','.join(map(str, asked_each)):<12} {start_end:>9} {shown:>4}/{n_lessons:<3} "
                          f"{rate(chat):>9} {rate(scenes):>9}   {_load()}", flush=True)
        for (variant, teacher_name), parts in totals.items():
            asked = [a for p in parts for a in p[0]]
            chat = [r for p in parts for r in p[2]]
            scenes = [r for p in parts for r in p[3]]
            print(f"{'all':<7} {variant:<9} {teacher_name:<7} {np.median(asked):5.1f} mean {np.mean(asked):4.2f}  "
                  f"start/end {sum(p[1] for p in parts):>3}   chat {sum(r['good'] for r in chat)}/{len(chat)}   "
                  f"scenes {sum(r['good'] for r in scenes)}/{len(scenes)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
