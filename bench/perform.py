"""Performing the five real actions in new scenes, judged by independent checkers.

For each action (around, toward, away from, next to, past): learn from one real
demonstration, answer as a truthful teacher (yes when the pattern holds on at least 80%
of the other recordings of the action), then perform in N random scenes (two blocks plus
0 to 2 other blocks in the way) in pybullet, and judge the executed trajectory with the
checkers below, written from the definitions of the actions, not from the patterns.

    .venv/bin/python bench/perform.py [--scenes 30] [--demo-index 0]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agent import realdata  # noqa: E402
from agent.core.learner import finish, start_lesson  # noqa: E402
from agent.perform import perform  # noqa: E402
from agent.teacher import TruthfulTeacher  # noqa: E402
from sim.scene import add_obstacles, random_scene  # noqa: E402
from sim.world import World  # noqa: E402

TL = ("theme", "landmark")


def _dist(traj, a, b):
    return np.linalg.norm(traj[:, a] - traj[:, b], axis=1)


def landmark_still(traj, a, b, block):
    return np.linalg.norm(traj[-1, b] - traj[0, b]) < 0.5 * block


def check_around(traj, a, b, block):
    rel = traj[:, a] - traj[:, b]
    ang = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
    steps = np.diff(ang)
    sweep = abs(ang[-1] - ang[0])
    one_way = np.all(steps <= 0.02) or np.all(steps >= -0.02)
    return sweep >= 1.1 * np.pi and one_way


def check_toward(traj, a, b, block):
    d = _dist(traj, a, b)
    return np.all(np.diff(np.maximum.accumulate(d[::-1])[::-1]) <= 0.1 * block + 1e-9) and \
        np.all(d[1:] <= np.minimum.accumulate(d)[:-1] + 0.1 * block) and d[-1] <= 2 / 3 * d[0]


def check_away(traj, a, b, block):
    d = _dist(traj, a, b)
    return np.all(d[1:] >= np.maximum.accumulate(d)[:-1] - 0.1 * block) and d[-1] >= 1.5 * d[0]


def check_next(traj, a, b, block):
    rel = traj[-1, a] - traj[-1, b]
    d = np.linalg.norm(rel)
    ang = np.degrees(np.arctan2(abs(rel[1]), abs(rel[0])))
    aligned = min(ang, 90 - ang) <= 20
    return d <= 1.3 * block and aligned


def check_past(traj, a, b, block):
    rel = traj[:, a] - traj[:, b]
    ang = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
    s, e, l = traj[0, a], traj[-1, a], traj[0, b]
    se, sl, el = np.linalg.norm(e - s), np.linalg.norm(l - s), np.linalg.norm(l - e)
    return se >= max(sl, el) and abs(ang[-1] - ang[0]) < np.pi


CHECKS = {"SlideAround": check_around, "SlideToward": check_toward, "SlideAway": check_away,
          "SlideNext": check_next, "SlidePast": check_past}


def scene_like(rng, start_blocks):
    """Two blocks at a random place and orientation on the table, the theme starting at a
    distance from the landmark like one of the demonstrations' (in block sizes, +-25%)."""
    for _ in range(1000):
        scene = random_scene(rng, 2)
        a, b = scene.objects
        d = float(rng.choice(start_blocks)) * rng.uniform(0.75, 1.25) * scene.block_size
        h = rng.uniform(-np.pi, np.pi)
        x, y = b.position[0] + d * np.cos(h), b.position[1] + d * np.sin(h)
        half = np.asarray(scene.table.size) / 2 - 2 * scene.block_size
        if abs(x) < half[0] and abs(y) < half[1] and d >= 1.5 * scene.block_size:
            return scene.with_objects([a.moved(x, y), b])
    raise RuntimeError("no scene fits the table")


def learn(demos, action, index):
    mine = realdata.select(demos, action)
    shown = mine[index % len(mine)]
    teacher = TruthfulTeacher.from_demos([d.demo for d in mine if d is not shown], TL)
    lesson = start_lesson([shown.demo], TL)
    while (q := lesson.queue.peek()) is not None:
        lesson.queue.answer(q.pattern, teacher(q.pattern))
    return finish(lesson, action)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=30)
    ap.add_argument("--demo-index", type=int, default=0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--verbose", action="store_true", help="say why each failure failed")
    ap.add_argument("--actions", default=",".join(CHECKS), help="comma-separated actions (default: all five)")
    args = ap.parse_args()
    demos = realdata.load()
    print(f"{'action':<12} {'success':>8} {'plans ok':>8} {'verified':>8} {'plan s med':>10} {'plan s max':>10}")
    with World() as world:
        for action in args.actions.split(","):
            check = CHECKS[action]
            concept = learn(demos, action, args.demo_index)
            rng = np.random.default_rng(args.seed)
            wins = plans = verified = 0
            times = []
            d_demo = concept.extent.get("start_blocks") or [3.0]
            for k in range(args.scenes):
                scene = scene_like(rng, d_demo)
                a, b = scene.ids
                scene = add_obstacles(scene, rng, a, b, int(rng.integers(0, 3)))
                result = perform(concept, scene, {"theme": a, "landmark": b}, world, rng)
                times.append(result.planning_s)
                plans += bool(result.plan and result.plan.ok)
                verified += result.ok
                if result.execution is not None:
                    ids = result.execution.objects
                    traj = result.execution.pos
                    ok = check(traj, ids.index(a), ids.index(b), scene.block_size) and \
                        landmark_still(traj, ids.index(a), ids.index(b), scene.block_size)
                    wins += bool(ok)
                if args.verbose and not (ok and result.ok):
                    print("   ", k, result.message[:160])
            n = args.scenes
            print(f"{action:<12} {wins / n:8.2f} {plans / n:8.2f} {verified / n:8.2f} "
                  f"{np.median(times):10.3f} {np.max(times):10.3f}")
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
