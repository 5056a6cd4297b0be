"""Concepts taught by TYPED moves in the default chat scene, then asked of other blocks.

Each lesson goes through the real dialogue (agent.session.Session with the real spaCy parser,
typed moves, the shipped question policy): a request naming a new word, the typed moves,
"done", then the questions answered by one of two teachers:

- `yes`: the chat user of the reproductions, who confirms everything asked (what the typed
  demonstration showed is what they meant: every question is about something it showed);
- `real`: agent.teacher.TruthfulTeacher with the real recordings of the action as its
  evidence (a person with the action in mind, who turns down what their demonstration
  showed by accident).

The concept learned is then asked of OTHER block pairs than the lesson's ("move the green
block around the red block"):

- `chat` runs: through the same Session (its performer bound to a pybullet world), so the
  performance happens in the session's own rearranged scene (agent.session.rearranged), as a
  chat user meets it;
- `scenes` runs: agent.perform.perform in scenes of bench/perform.py's whole range
  (sim.scene.task_scene: random yaw for every block, the mover from touching the landmark to
  the far side of the table, 0-3 other blocks, also in the way).

Every run is judged by bench/perform.py's independent checkers (written from the actions'
definitions, not from the learned patterns). Some typed lessons show something the checker
does not call the action (the chat's "past": the red block to the west of the blue one, then
round it to its east, goes round more than half-way and ends 0.84 of the way along; a
"toward" that ends beside the landmark from 50 degrees off): an agent that does what it was
shown cannot pass there. Success is counted over the lessons whose typed demonstration the
checker accepts; the others are printed on rows of their own ("demonstration rejected"). Part of the data is kept out of tuning: the
lessons marked held out (other phrasings and moves) and the scene seeds from HELD_OUT_SEED on
(`--part held-out`); `--part tuning` is what changes were decided on.

    .venv/bin/python bench/typed.py [--part tuning|held-out|both] [--scenes 4] [--teachers yes,real]
        [--actions around,toward,...] [--from-lesson N] [--verbose]

Lessons from FIRST_ADJACENT on begin right next to the landmark (away), end right next to it
(toward) or pass it touching (past): `--from-lesson 28` runs those alone.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agent import realdata  # noqa: E402
from agent.app import CHAT_SCENE, WorldPerformer  # noqa: E402
from agent.dialogue import State  # noqa: E402
from agent.perform import perform  # noqa: E402
from agent.session import Session  # noqa: E402
from agent.store import ConceptStore  # noqa: E402
from agent.teacher import TruthfulTeacher  # noqa: E402
from sim.scene import scene_from_json, task_scene  # noqa: E402
from sim.world import World  # noqa: E402


def _bench_perform():
    spec = importlib.util.spec_from_file_location("bench_perform", Path(__file__).resolve().parent / "perform.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


BP = _bench_perform()
TL = ("theme", "landmark")
HELD_OUT_SEED = 100_000
"""Scene seeds from here on are never used while tuning."""

ACTION = {"around": "SlideAround", "toward": "SlideToward", "away": "SlideAway", "next": "SlideNext",
          "past": "SlidePast"}
ASK = {"around": "{verb} the {a} block around the {b} block", "toward": "{verb} the {a} block toward the {b} block",
       "away": "{verb} the {a} block away from the {b} block", "next": "{verb} the {a} block next to the {b} block",
       "past": "{verb} the {a} block past the {b} block"}
VERBS = ("move", "slide", "push")

# (action, lines typed, held out): lessons in the default scene (red south of green, blue to the
# north-east), the request first, then the moves, then "done"
LESSONS = (
    ("around", ("move the red block around the green block", "move the red block to the east of the green block",
                "now to its north", "now to its west", "now to its south", "done"), False),
    ("around", ("move the red block around the blue block", "it moves to the north of the blue block",
                "now to its west", "now to its south", "now to its east", "done"), False),
    ("around", ("move the red block round the green block", "push it round to the east of the green block",
                "now round to its north", "then round to its west", "and round to its south", "done"), True),
    ("around", ("take the blue block around the green block", "move it to the south of the green block",
                "now to its east", "now to its north", "now to its west", "done"), False),
    ("around", ("move the green block around the red block", "move it to the west of the red block",
                "now to its south", "now to its east", "now to its north", "done"), True),
    ("toward", ("push the red block toward the blue one", "move the red block to the west of the blue block",
                "move the red block next to the blue block", "done"), False),
    ("toward", ("push the blue one toward the green one", "move it 2 blocks to the left", "now 2 blocks down",
                "done"), False),
    ("toward", ("nudge the blue block towards the green one", "slide it 4 blocks left and then 3 blocks down",
                "done"), True),
    ("toward", ("move the green block toward the blue block", "move it 2 blocks to the right", "now 2 blocks up",
                "done"), False),
    ("away", ("shove the red block away from the green block", "push it 4 blocks down", "done"), False),
    ("away", ("nudge the blue block away from the green block", "move it 2 blocks up", "then 4 blocks to the right",
              "done"), False),
    ("away", ("move the green block away from the red block", "move it 3 blocks up", "done"), True),
    ("away", ("push the red block away from the blue block", "move it 3 blocks down", "done"), False),
    ("next", ("put the red block next to the blue block", "move it next to the blue block", "done"), False),
    ("next", ("move the blue block next to the green block", "move it to the east of the green block",
              "now next to the green block", "done"), False),
    ("next", ("slide the green block next to the blue block", "move it next to the blue block", "done"), True),
    ("past", ("move the red block past the blue block", "it moves to the west of the blue block", "now to its east",
              "done"), False),
    ("past", ("slide the red block past the green block", "move it 2 blocks to the right", "now 6 blocks up",
              "done"), False),
    ("next", ("put the green block next to the red block", "move it next to the red block", "done"), False),
    ("past", ("move the green block past the blue block", "move it 8 blocks to the right", "done"), False),
    ("past", ("move the blue block past the green block", "move it 8 blocks to the left", "done"), True),
    # widened once most of the above came out at 1.00 (appended, so that their seeds stay)
    ("away", ("move the blue block away from the red block", "slide it 3 blocks to the right", "now 2 blocks up",
              "done"), False),
    ("toward", ("move the red block toward the blue block", "move it 3 blocks to the right", "then 3 blocks up",
                "done"), False),
    ("past", ("move the red block past the green block", "move it 2 blocks to the left", "now 5 blocks up", "done"),
     False),
    ("away", ("push the green block away from the red block", "move it 5 blocks up", "done"), True),
    ("next", ("put the blue block next to the red block", "move it next to the red block", "done"), True),
    ("past", ("slide the blue block past the red block", "move it 9 blocks down", "done"), True),
    ("around", ("move the blue block around the green block", "move it to the north of the green block",
                "now to its west", "now to its south", "now to its east", "done"), True),
    # widened again: ways that begin or end right next to the landmark, and passes that go by
    # touching it (an away shown from right next to the landmark was refused in every scene)
    ("away", ("push the red block away from the blue block", "it starts next to the blue block",
              "now 4 blocks farther from it", "done"), False),
    ("away", ("push the blue block away from the red block", "it starts next to the red block",
              "push it 4 blocks to the right", "done"), False),
    ("toward", ("move the blue block toward the red block", "it starts 6 blocks east of the red block",
                "now next to the red block", "done"), False),
    ("past", ("move the red block past the blue block", "it starts 4 blocks west of the blue block",
              "now 1 block down", "now 8 blocks to the right", "done"), False),
    ("away", ("move the blue block away from the green block", "it starts right next to the green block",
              "move it 3 blocks up", "now 2 blocks to the right", "done"), True),
    ("away", ("slide the green block away from the red block", "first put it next to the red block",
              "now 5 blocks farther from it", "done"), True),
    ("toward", ("slide the red block toward the green block", "it starts 7 blocks west of the green block",
                "now next to the green block", "done"), True),
    ("toward", ("move the red block toward the green block", "first put it 5 blocks west of the green block",
                "now 3 blocks to the right", "now next to the green block", "done"), True),
    ("past", ("move the blue block past the green block", "it starts 3 blocks south of the green block",
              "now 1 block to the left", "now 6 blocks up", "done"), True),
    ("past", ("slide the green block past the blue block", "it starts 4 blocks east of the blue block",
              "now 1 block up", "now 8 blocks to the left", "done"), True),
)
FIRST_ADJACENT = 28
"""The index of the first lesson that begins or ends right next to the landmark (or passes touching it)."""


def _load() -> str:
    return "load {:.1f}/{:.1f}/{:.1f}".format(*os.getloadavg())


def teach(session: Session, lines, answer):
    """Type the lesson, answer its questions with `answer(question) -> str`; the binding taught
    and the number of questions asked, or a string saying why the lesson went wrong."""
    reply = None
    for line in lines:
        reply = session.handle_text(line)
    if session.state is not State.VERIFYING or session.pending is None:
        return f"no questions after the lesson: {reply.texts[-1] if reply else ''}"
    binding = dict(session.pending.binding)
    asked = 0
    while session.state is State.VERIFYING and asked < 20:
        reply = session.handle_text(answer(reply.acts[-1].question))
        asked += 1
    return binding, asked


def why(action, result, a, b, block):
    """A few numbers of the executed action for a failure line (what its checker looks at)."""
    ex = result.execution
    if ex is None:
        return ""
    ia, ib = ex.objects.index(a), ex.objects.index(b)
    pos = ex.pos
    d = np.linalg.norm(pos[:, ia] - pos[:, ib], axis=1) / block
    ang = np.degrees(BP._bearing(pos, ia, ib))
    out = f" [d {d[0]:.1f}->{d[-1]:.1f} min {d.min():.1f}, bearing {ang[-1] - ang[0]:+.0f} deg"
    if action == "past":
        s, e, l = pos[0, ia], pos[-1, ia], pos[0, ib]
        v = e - s
        n = float(np.linalg.norm(v))
        if n > 0:
            out += f", along {float(np.dot(l - s, v)) / n ** 2:.2f}, side {abs(float(v[0] * (l - s)[1] - v[1] * (l - s)[0])) / n / block:.1f}, length {n / block:.1f}"
    return out + "]"


def _pairs(ids, taught):
    out = [(a, b) for a in ids for b in ids if a != b and (a, b) != (taught["theme"], taught["landmark"])]
    return out


def run_lesson(world, parser, action, lines, teacher_name, teacher, seeds, verbose):
    rows = []
    base = scene_from_json(CHAT_SCENE)
    check = BP.CHECKS[ACTION[action]]
    with tempfile.TemporaryDirectory() as tmp, ConceptStore(Path(tmp) / "c.db") as store:
        performer = WorldPerformer(perform, np.random.default_rng(seeds[0]))
        performer._world = world
        session = Session("bench", parse=parser.parse, store=store, scene=base, performer=None,
                          rng=np.random.default_rng(seeds[0]))
        answer = (lambda q: "yes") if teacher is None else teacher.reply
        taught = teach(session, lines, answer)
        if isinstance(taught, str):
            print(f"    LESSON FAILED {action} {lines[0]!r} ({teacher_name}): {taught}", flush=True)
            return [dict(kind=k, ok=False, good=False, acted=False, planning_s=0.0, cpu_s=0.0, asked=0, shown=True)
                    for k in ("chat", "scenes") for _ in seeds]
        binding, asked = taught
        demo = session.last_demo
        ia, ib = demo.objects.index(binding["theme"]), demo.objects.index(binding["landmark"])
        shown = bool(check(demo.pos, ia, ib, demo.block_size))
        if verbose:
            print(f"    lesson {lines[0]!r} ({teacher_name}): {asked} questions, the typed demonstration itself "
                  f"{'passes' if shown else 'FAILS'} the checker; confirmed: "
                  + "; ".join(p.key for p in store.get(store.names()[0]).confirmed), flush=True)
        names = store.names()
        concept = store.get(names[0]) if len(names) == 1 else None
        session.performer = performer
        pairs = _pairs(list(base.ids), binding)
        for k, seed in enumerate(seeds):
            a, b = pairs[k % len(pairs)]
            session.rng = np.random.default_rng(seed)
            performer.rng = np.random.default_rng(seed)
            text = ASK[action].format(verb=VERBS[k % len(VERBS)], a=a, b=b)
            t0 = time.perf_counter()
            reply = session.handle_text(text)
            wall = time.perf_counter() - t0
            result = performer.last
            performer.last = None
            if result is None:
                rows.append(dict(kind="chat", ok=False, good=False, acted=False, planning_s=wall, cpu_s=0.0,
                                 asked=asked, shown=shown))
                if verbose:
                    print(f"    {action} chat {teacher_name} seed {seed} {text!r}: NOT PERFORMED {reply.texts}")
                continue
            good = BP.judge(result, check, a, b, base.block_size)
            rows.append(dict(kind="chat", ok=bool(result.ok), good=good, acted=result.execution is not None,
                             planning_s=result.planning_s, cpu_s=result.planning_cpu_s, asked=asked, shown=shown))
            if verbose and not (good and result.ok):
                print(f"    {action} chat {teacher_name} seed {seed} {text!r} ({lines[0]!r}): said "
                      f"{'done' if result.ok else 'not done'}, checker {'yes' if good else 'no'}; "
                      f"{result.message[:220]}{why(action, result, a, b, base.block_size)}", flush=True)
        if concept is None:
            return rows
        for seed in seeds:
            rng = np.random.default_rng(seed)
            scene, a, b = task_scene(rng)
            result = perform(concept, scene, {"theme": a, "landmark": b}, world, rng)
            good = BP.judge(result, check, a, b, scene.block_size)
            rows.append(dict(kind="scenes", ok=bool(result.ok), good=good, acted=result.execution is not None,
                             planning_s=result.planning_s, cpu_s=result.planning_cpu_s, asked=asked, shown=shown))
            if verbose and not (good and result.ok):
                d0 = float(np.linalg.norm(np.subtract(scene.get(a).position, scene.get(b).position))) / scene.block_size
                print(f"    {action} scenes {teacher_name} seed {seed} d0 {d0:.1f} others {len(scene.objects) - 2} "
                      f"({lines[0]!r}): said {'done' if result.ok else 'not done'}, checker "
                      f"{'yes' if good else 'no'}; {result.message[:220]}{why(action, result, a, b, scene.block_size)}", flush=True)
    return rows


def summary(rows) -> str:
    n = len(rows)
    if not n:
        return "   0"
    times = np.array([r["planning_s"] for r in rows])
    cpu = np.array([r["cpu_s"] for r in rows])
    good, false_done, acted_failed, refused = BP.outcomes(rows)
    return (f"{n:4d} {good / n:8.2f} {false_done:6d} {acted_failed:6d} {refused:6d} {np.median(times):7.2f} "
            f"{np.percentile(times, 95):7.2f} {np.median(cpu):7.2f} {np.percentile(cpu, 95):7.2f} "
            f"{np.median([r['asked'] for r in rows]):5.1f}")


HEADER = (f"{'action':<8} {'part':<9} {'teacher':<7} {'runs':<6} {'n':>4} {'success':>8} {'false':>6} {'acted':>6} "
          f"{'refus':>6} {'plan s':>7} {'p95 s':>7} {'cpu s':>7} {'cpu p95':>7} {'asked':>5}")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--part", choices=("tuning", "held-out", "both"), default="tuning")
    ap.add_argument("--scenes", type=int, default=4, help="runs of each kind per lesson and teacher (default 4)")
    ap.add_argument("--teachers", default="yes,real")
    ap.add_argument("--actions", default=",".join(ACTION))
    ap.add_argument("--verbose", action="store_true", help="say why each failure failed")
    ap.add_argument("--from-lesson", type=int, default=0,
                    help=f"only the lessons from this index on (their seeds stay); {FIRST_ADJACENT}: the ones that "
                         "begin or end right next to the landmark")
    args = ap.parse_args()
    from nlu.parse import Parser

    demos = realdata.load()
    actions = args.actions.split(",")
    parts = ["tuning", "held-out"] if args.part == "both" else [args.part]
    print(f"bench/typed.py, {_load()} at start, {os.cpu_count()} cores", flush=True)
    print(HEADER, flush=True)
    totals: dict[tuple[str, str], list] = {}
    rejected: dict[tuple[str, str], list] = {}
    with Parser() as parser, World() as world:
        for action in actions:
            for part in parts:
                held = part == "held-out"
                seed0 = HELD_OUT_SEED if held else 0
                for teacher_name in args.teachers.split(","):
                    teacher = None if teacher_name == "yes" else TruthfulTeacher.from_demos(
                        [d.demo for d in realdata.select(demos, ACTION[action])], TL)
                    rows = []
                    for li, (act, lines, held_lesson) in enumerate(LESSONS):
                        if act != action or held_lesson != held or li < args.from_lesson:
                            continue
                        seeds = [seed0 + 1000 * li + k for k in range(args.scenes)]
                        rows += run_lesson(world, parser, action, lines, teacher_name, teacher, seeds, args.verbose)
                    for kind in ("chat", "scenes"):
                        mine = [r for r in rows if r["kind"] == kind and r["shown"]]
                        totals.setdefault((part, kind), []).extend(mine)
                        print(f"{action:<8} {part:<9} {teacher_name:<7} {kind:<6} {summary(mine)}   {_load()}",
                              flush=True)
                        other = [r for r in rows if r["kind"] == kind and not r["shown"]]
                        if other:
                            rejected.setdefault((part, kind), []).extend(other)
                            print(f"{action:<8} {part:<9} {teacher_name:<7} {kind:<6} {summary(other)}   "
                                  "(lessons whose typed demonstration the checker rejects)", flush=True)
        for (part, kind), rows in totals.items():
            print(f"{'all':<8} {part:<9} {'':<7} {kind:<6} {summary(rows)}   {_load()}", flush=True)
        for (part, kind), rows in rejected.items():
            print(f"{'all':<8} {part:<9} {'':<7} {kind:<6} {summary(rows)}   (demonstration rejected)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
