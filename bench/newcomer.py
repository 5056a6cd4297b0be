"""Typed lessons as newcomers type them, against lessons from recordings, in the same unseen scenes.

For each typed lesson (tests/test_newcomer.py's transcripts: the issue's and five written the
way a newcomer types; and HELD_OUT, written for this benchmark and never used while building
typed moves), the session learns the concept from the typed moves with the truthful teacher
(the real recordings of the action, agent.teacher), counting the questions. The same action is
also learned from real recordings (bench/perform.py's `learn`, demo indices 0 and 1). Every
concept then performs in the same N scenes: two blocks at any rotation (with --yaw), the mover
1.5 to 7 blocks from the landmark in any direction, 0 to 2 other blocks in the way; success is
bench/perform.py's verdict (its independent checker, the landmark staying put, nothing knocked),
'verified' the agent's own check; 'demo ok' says whether the typed demonstration itself passes that checker (a lesson
that shows less than the checker asks, such as a push away to 1.2 times the distance, cannot
teach more than it shows).

    .venv/bin/python bench/newcomer.py [--scenes 10] [--yaw] [--held-out-only] [--only LESSON] [--verbose]
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from agent import realdata  # noqa: E402
from agent.app import CHAT_SCENE  # noqa: E402
from agent.dialogue import State  # noqa: E402
from agent.perform import perform  # noqa: E402
from agent.session import Session  # noqa: E402
from agent.store import ConceptStore  # noqa: E402
from agent.teacher import TruthfulTeacher  # noqa: E402
from nlu.parse import Parser  # noqa: E402
from sim.scene import add_obstacles, random_scene, scene_from_json  # noqa: E402
from sim.world import World  # noqa: E402
from test_newcomer import ACTIONS, TRANSCRIPTS  # noqa: E402

HELD_OUT = {
    "around, green round red": ["slide the green block round the red block",
                                "move it round to the west of the red block", "then round to its south",
                                "then round to its east", "done"],
    "away, push left": ["push the red block away from the blue block", "move it 3 blocks to the left", "done"],
    "toward, shove twice": ["shove the blue block toward the red block", "push it 3 blocks down",
                            "then 4 blocks to the left", "done"],
    "next to, slide": ["slide the green block next to the red block", "move it next to the red block", "done"],
    "past, nudge": ["nudge the red block past the blue block", "move it 4 blocks to the right", "now 8 blocks up",
                    "done"],
}
"""Lessons written for this benchmark only: nothing in agent/typed.py or the parser was tuned on them."""

TL = ("theme", "landmark")
SEED_OF = {name: k for k, name in enumerate([*TRANSCRIPTS, *HELD_OUT])}


def _bench_perform():
    spec = importlib.util.spec_from_file_location("bench_perform", ROOT / "bench" / "perform.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def typed_concept(parser, lines, teacher_for, tmp):
    """The concept a session learns from typed lines with truthful answers; (concept, questions,
    binding, why not, the typed demonstration)."""
    with ConceptStore(Path(tmp) / f"{abs(hash(tuple(lines)))}.db") as store:
        s = Session("bench", parse=parser.parse, store=store, scene=scene_from_json(CHAT_SCENE))
        reply = None
        for line in lines:
            reply = s.handle_text(line)
        if s.state is not State.VERIFYING:
            return None, 0, None, reply.texts[-1], None
        name, binding = s.pending.concept, dict(s.pending.binding)
        teacher = teacher_for(ACTIONS[name])
        asked = 0
        while s.state is State.VERIFYING:
            asked += 1
            reply = s.handle_text(teacher.reply(reply.acts[-1].question))
        return store.get(name), asked, binding, "", s.last_demo


def scenes(rng, n, yaw):
    """Two blocks (any rotation with yaw), the mover 1.5-7 blocks from the landmark, 0-2 in the way."""
    out = []
    while len(out) < n:
        scene = random_scene(rng, 2, random_yaw=yaw)
        a, b = scene.objects
        d = rng.uniform(1.5, 7.0) * scene.block_size
        h = rng.uniform(-math.pi, math.pi)
        x, y = b.position[0] + d * math.cos(h), b.position[1] + d * math.sin(h)
        half = np.asarray(scene.table.size) / 2 - 2 * scene.block_size
        if abs(x) >= half[0] or abs(y) >= half[1]:
            continue
        scene = scene.with_objects([a.moved(x, y), b])
        out.append(add_obstacles(scene, rng, a.id, b.id, int(rng.integers(0, 3))))
    return out


def judge(concept, scene_list, world, bp, action, rng, verbose=False):
    wins = verified = 0
    times = []
    for k, scene in enumerate(scene_list):
        a, b = scene.ids[:2]
        result = perform(concept, scene, {"theme": a, "landmark": b}, world, rng)
        times.append(result.planning_s)
        verified += bool(result.ok)
        won = bp.judge(result, bp.CHECKS[action], a, b, scene.block_size)  # bench/perform.py's verdict
        wins += won
        if verbose:
            d = np.linalg.norm(np.subtract(scene.objects[0].position, scene.objects[1].position)) / scene.block_size
            print(f"    scene {k}: {d:.1f} blocks apart, {len(scene.objects) - 2} in the way, "
                  f"{'checked' if won else 'not checked'}, {'verified' if result.ok else 'not verified'}, "
                  f"{result.planning_s:.1f} s: {result.message}")
    return wins, verified, times


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", type=int, default=10)
    ap.add_argument("--yaw", action="store_true", help="blocks at any rotation")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--held-out-only", action="store_true")
    ap.add_argument("--verbose", action="store_true", help="each scene of the typed concepts")
    ap.add_argument("--only", action="append", default=[], metavar="LESSON",
                    help="run only this lesson (by its name; repeatable)")
    args = ap.parse_args()
    bp = _bench_perform()
    demos = realdata.load()
    teachers: dict[str, TruthfulTeacher] = {}

    def teacher_for(action):
        if action not in teachers:
            teachers[action] = TruthfulTeacher.from_demos([d.demo for d in realdata.select(demos, action)], TL)
        return teachers[action]

    lessons = [("held out", n, lines) for n, lines in HELD_OUT.items()]
    if not args.held_out_only:
        lessons = [("tests", n, lines) for n, lines in TRANSCRIPTS.items()] + lessons
    if args.only:
        lessons = [x for x in lessons if x[1] in args.only]
    recorded: dict[str, list] = {}
    t0 = time.perf_counter()
    print(f"{'set':<9} {'lesson':<26} {'demo ok':>7} {'questions':>9} {'typed ok':>8} {'verified':>8} "
          f"{'recorded ok':>11} {'plan s med':>10}")
    totals = {"held out": [0, 0, 0, 0], "tests": [0, 0, 0, 0]}
    with World() as world, Parser() as parser, tempfile.TemporaryDirectory() as tmp:
        for group, name, lines in lessons:
            k = SEED_OF[name]  # a lesson's scenes do not depend on which others are run
            concept, asked, binding, why, demo = typed_concept(parser, lines, teacher_for, tmp)
            if concept is None:
                print(f"{group:<9} {name:<26} the lesson did not reach the questions: {why}")
                continue
            action = ACTIONS[concept.name]
            a, b = demo.index(binding["theme"]), demo.index(binding["landmark"])
            shown = bool(bp.CHECKS[action](demo.pos, a, b, demo.block_size))  # the typed demo, by the same checker
            scene_list = scenes(np.random.default_rng(args.seed + k), args.scenes, args.yaw)
            wins, verified, times = judge(concept, scene_list, world, bp, action, np.random.default_rng(0),
                                          args.verbose)
            if action not in recorded:
                recorded[action] = [bp.learn(demos, action, i)[0] for i in (0, 1)]
            rec = [judge(c, scene_list, world, bp, action, np.random.default_rng(0))[0] for c in recorded[action]]
            n = len(scene_list)
            tot = totals[group]
            tot[0] += wins
            tot[1] += sum(rec)
            tot[2] += n
            tot[3] += len(rec) * n
            print(f"{group:<9} {name:<26} {'yes' if shown else 'no':>7} {asked:>9} {wins / n:8.2f} {verified / n:8.2f} "
                  f"{sum(rec) / (len(rec) * n):11.2f} {np.median(times):10.2f}")
            sys.stdout.flush()
    for group, (w, r, n, m) in totals.items():
        if n:
            print(f"{group}: typed concepts {w}/{n} = {w / n:.2f}; concepts from recordings {r}/{m} = {r / m:.2f}")
    print(f"{time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
