"""Performing the five real actions in new scenes of any setup, judged by independent checkers.

For each action (around, toward, away from, next to, past) and each of several real
development demonstrations: learn the concept from that one demonstration with the truthful
teacher (agent.teacher.TruthfulTeacher, the other recordings of the action as its evidence;
the shipped question policy, grouped questions, learner.teach: what it does not ask about
becomes the concept's soft preferences), then perform it in new scenes
drawn from the whole range a person may set up (sim.scene.task_scene: every block at a
random yaw, the mover from touching the landmark to the far side of the table, 0-3 other
blocks anywhere, also in the way), in pybullet, and judge the executed action with the
checkers below. They are written from the definitions of the actions (what a person who
watches would call "around", "toward", ...), not from the learned patterns; on the real
recordings they accept their own action and reject the others (printed first).

Part of the data is kept out of all tuning: the demos of index 6 and 7 of each action
(Session2:1 and Session2:2) and the scene seeds from HELD_OUT_SEED on; `--part fresh` runs the
same demos in scenes from FRESH_SEED on, `--part fresh2` in scenes from FRESH2_SEED on, and
`--part fresh3` in scenes from FRESH3_SEED on, and `--part fresh4` in scenes from FRESH4_SEED on
(the newest part, looked at once at the end of a round of changes). The parts are reported separately.

A run counts as a success when the agent says it is done and the checker accepts what it
did. "false done" counts the runs where it said done and the checker disagrees; "acted,
failed" those where it executed the action and then said it did not match; "refused" those
where it said before acting that it could not; "setup" the fraction of runs that first put the
mover where it could begin (or moved other blocks out of the way). Planning times are
wall-clock (they grow with the machine's load, printed with them) and CPU seconds of the
planning thread.

    .venv/bin/python bench/perform.py [--scenes 6] [--part both|tuning|held-out|fresh|fresh2|fresh3|fresh4]
        [--actions SlideAround,...] [--ask N] [--verbose]

`--ask N` simulates a short lesson on a learner that still confirms everything: only the
first N confirmed patterns (in the order they were asked) stay confirmed, the others become
soft preferences (Concept.preferred).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agent import realdata  # noqa: E402
from agent.core.learner import finish, start_lesson, teach  # noqa: E402
from agent.perform import perform  # noqa: E402
from agent.teacher import TruthfulTeacher  # noqa: E402
from sim.scene import Block, separation, task_scene  # noqa: E402
from sim.world import World  # noqa: E402

TL = ("theme", "landmark")
TUNING_DEMOS = tuple(range(6))
HELD_OUT_DEMOS = (6, 7)
HELD_OUT_SEED = 100_000
"""Scene seeds from here on are never used while tuning the planner."""
FRESH_SEED = 200_000
"""A second held-out part (the same held-out demos, scene seeds from here on): the first one was
looked at while deciding whether a change stays, so it no longer measures unseen setups; this one
is run once a change is decided on tuning, never to decide it."""
FRESH2_SEED = 300_000
"""A third held-out part (scene seeds from here on): `fresh` was looked at twice while deciding
changes; this one is looked at once, at the end of a round of changes, never to decide one."""
FRESH3_SEED = 400_000
"""A fourth held-out part (scene seeds from here on): `fresh2` was looked at at the end of two rounds
of changes and its misses were read; this one was first run at the end of the next round."""
FRESH4_SEED = 500_000
"""A fifth held-out part (scene seeds from here on): `fresh3`'s misses were read in the round after
it was first run; this one is run once, at the end of that round."""


def _dist(traj, a, b):
    return np.linalg.norm(traj[:, a] - traj[:, b], axis=1)


def _bearing(traj, a, b):
    rel = traj[:, a] - traj[:, b]
    return np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))


def landmark_still(traj, a, b, block):
    """The landmark ends where it began (within a quarter block) and never strays a half block."""
    off = np.linalg.norm(traj[:, b] - traj[0, b], axis=1)
    return bool(off[-1] < 0.25 * block and off.max() < 0.5 * block)


def check_around(traj, a, b, block, yaw=None):
    """Around: the theme goes round the landmark, more than half-way round, one way: what
    its bearing goes back in all (people's recordings wobble by up to a sixth) is under a
    fifth of how far it goes round."""
    ang = _bearing(traj, a, b)
    sweep = ang[-1] - ang[0]
    steps = np.diff(ang) * np.sign(sweep)
    back = -float(steps[steps < 0].sum())
    return bool(abs(sweep) >= 1.1 * np.pi and back <= 0.2 * abs(sweep))


def _monotone(d, sign, block):
    """The distance never goes against `sign` (-1 nearer, +1 farther) by more than a quarter block."""
    best = np.minimum.accumulate(d) if sign < 0 else np.maximum.accumulate(d)
    return bool(np.all(sign * (best - d) <= 0.25 * block + 1e-9))


def check_toward(traj, a, b, block, yaw=None):
    """Toward: the theme heads for the landmark, never getting farther, and ends clearly
    nearer: by two blocks, or by half the room there was between the two (the centres cannot
    come nearer than a block) when it started closer than five."""
    d = _dist(traj, a, b)
    ang = _bearing(traj, a, b)
    return bool(_monotone(d, -1, block) and d[0] - d[-1] >= min(2 * block, (d[0] - block) / 2)
                and abs(ang[-1] - ang[0]) <= np.pi / 4)


def check_away(traj, a, b, block, yaw=None):
    """Away: the theme leaves the landmark, never getting nearer, and ends at least two
    blocks farther than it began."""
    d = _dist(traj, a, b)
    ang = _bearing(traj, a, b)
    return bool(_monotone(d, +1, block) and d[-1] - d[0] >= 2 * block and abs(ang[-1] - ang[0]) <= np.pi / 4)


def _gap(traj, yaw, k, a, b, block):
    """Gap between the two footprints (separating axes) at sample k, metres."""
    ya = 0.0 if yaw is None else float(yaw[k, a])
    yb = 0.0 if yaw is None else float(yaw[k, b])
    return separation(Block("a", "red", block, tuple(traj[k, a]), ya), Block("b", "red", block, tuple(traj[k, b]), yb))


def check_next(traj, a, b, block, yaw=None):
    """Next to: the theme ends beside the landmark, its footprint within 0.3 block of the
    landmark's and facing one of its sides (not off a corner), having not been there at the start."""
    yb = 0.0 if yaw is None else float(yaw[-1, b])
    c, s = np.cos(-yb), np.sin(-yb)
    rel = traj[-1, a] - traj[-1, b]
    local = np.array([c * rel[0] - s * rel[1], s * rel[0] + c * rel[1]])
    facing = np.abs(local).min() <= 0.75 * block
    return bool(_gap(traj, yaw, -1, a, b, block) <= 0.3 * block and facing
                and _gap(traj, yaw, 0, a, b, block) > 0.5 * block)


def check_past(traj, a, b, block, yaw=None):
    """Past: the theme goes by the landmark and beyond it: the landmark lies alongside its
    way from start to end (between a fifth and four fifths of it), no farther to the side
    than the way is long, and the theme does not go round it."""
    s, e, l = traj[0, a], traj[-1, a], traj[0, b]
    v = e - s
    length = float(np.linalg.norm(v))
    if length < block:
        return False
    along = float(np.dot(l - s, v)) / length ** 2
    side = abs(float(v[0] * (l - s)[1] - v[1] * (l - s)[0])) / length
    ang = _bearing(traj, a, b)
    return bool(0.2 <= along <= 0.8 and side <= length and abs(ang[-1] - ang[0]) < np.pi)


CHECKS = {"SlideAround": check_around, "SlideToward": check_toward, "SlideAway": check_away,
          "SlideNext": check_next, "SlidePast": check_past}


def checker_matrix(demos) -> dict[str, dict[str, float]]:
    """Fraction of the real recordings of each action (rows) that each checker accepts (a
    running median of half a second first: the tracker's jitter is no motion)."""
    def median(x, n=15):
        padded = np.concatenate([np.repeat(x[:1], n // 2, axis=0), x, np.repeat(x[-1:], n // 2, axis=0)])
        return np.median(np.lib.stride_tricks.sliding_window_view(padded, n, axis=0), axis=-1)

    out: dict[str, dict[str, float]] = {}
    for d in demos:
        pos = median(d.demo.pos)
        yaw = None if d.demo.yaw is None else median(np.unwrap(d.demo.yaw, axis=0))
        row = out.setdefault(d.action, {})
        for name, check in CHECKS.items():
            row.setdefault(name, []).append(check(pos, 0, 1, d.demo.block_size, yaw))
    return {a: {n: float(np.mean(v)) for n, v in row.items()} for a, row in out.items()}


def learn(demos, action, index, ask=None):
    """The concept a truthful teacher's lesson gives from demo `index` of `action`, and the demo:
    the shipped question policy as a user meets it (grouped questions, "which part is wrong?"),
    the teacher's evidence the other recordings of the action. The patterns the policy does not
    ask about arrive as the concept's soft preferences (Concept.preferred)."""
    mine = realdata.select(demos, action)
    shown = mine[index % len(mine)]
    teacher = TruthfulTeacher.from_demos([d.demo for d in mine if d is not shown], TL)
    lesson = start_lesson([shown.demo], TL)
    teach(lesson, teacher.all, group=True)
    concept = finish(lesson, action)
    if ask is not None and len(concept.confirmed) > ask:
        concept = replace(concept, confirmed=concept.confirmed[:ask],
                          preferred=tuple(concept.preferred) + concept.confirmed[ask:])
    return concept, shown, lesson.queue.n_asked  # "which part is wrong?" is a question too


def judge(result, check, a, b, block):
    """Whether the executed action is what the checker calls the action, without knocking anything."""
    ex = result.execution
    if ex is None:
        return False
    ids = ex.objects
    ia, ib = ids.index(a), ids.index(b)
    clean = ex.is_ok and not any(r.pushed for r in ex.steps)
    return bool(clean and check(ex.pos, ia, ib, block, ex.yaw) and landmark_still(ex.pos, ia, ib, block))


def _load() -> str:
    return "load {:.1f}/{:.1f}/{:.1f}".format(*os.getloadavg())


def run_part(world, demos, action, demo_indices, seed0, n_scenes, ask, verbose, budget):
    check = CHECKS[action]
    rows = []
    for index in demo_indices:
        concept, shown, n_asked = learn(demos, action, index, ask)
        for k in range(n_scenes):
            seed = seed0 + 1000 * index + k
            rng = np.random.default_rng(seed)
            scene, a, b = task_scene(rng)
            d0 = float(np.linalg.norm(np.subtract(scene.get(a).position, scene.get(b).position))) / scene.block_size
            t0 = time.perf_counter()
            result = perform(concept, scene, {"theme": a, "landmark": b}, world, rng, **budget)
            wall = time.perf_counter() - t0
            good = judge(result, check, a, b, scene.block_size)
            acted = result.execution is not None
            rows.append(dict(ok=bool(result.ok), good=good, acted=acted, planning_s=result.planning_s,
                             cpu_s=result.planning_cpu_s, wall_s=wall,
                             setup=bool(getattr(result, "setup", None)), d0=d0, n=len(scene.objects) - 2,
                             asked=n_asked, confirmed=len(concept.confirmed), preferred=len(concept.preferred)))
            if verbose == "each":
                print(f"    {action} demo {shown.selector} seed {seed} d0 {d0:.1f} others {len(scene.objects) - 2}: "
                      f"{'ok' if good and result.ok else 'MISS'} wall {wall:.2f} s planning {result.planning_s:.2f} s "
                      f"cpu {result.planning_cpu_s:.2f} s setup {bool(getattr(result, 'setup', None))}", flush=True)
            if verbose and not (good and result.ok):
                print(f"    {action} demo {shown.selector} seed {seed} d0 {d0:.1f} others {len(scene.objects) - 2}: "
                      f"said {'done' if result.ok else 'not done'}, checker {'yes' if good else 'no'}; "
                      f"{result.message[:200]}", flush=True)
    return rows


def outcomes(rows) -> tuple[int, int, int, int]:
    """How runs ended (rows with ok: the agent said done, good: the checker agrees, acted: it
    executed the action): successes, false dones, acted then failed, refused before acting."""
    good = sum(r["good"] and r["ok"] for r in rows)
    false_done = sum(r["ok"] and not r["good"] for r in rows)
    acted_failed = sum(r["acted"] and not r["ok"] for r in rows)
    refused = sum(not r["acted"] and not r["ok"] for r in rows)
    return good, false_done, acted_failed, refused


def summary(rows) -> str:
    n = len(rows)
    times = np.array([r["planning_s"] for r in rows])
    cpu = np.array([r["cpu_s"] for r in rows])
    good, false_done, acted_failed, refused = outcomes(rows)
    return (f"{n:4d} {good / n:8.2f} {sum(r['good'] for r in rows) / n:8.2f} {false_done:6d} {acted_failed:6d} "
            f"{refused:6d} {np.median(times):7.2f} {np.percentile(times, 95):7.2f} {times.max():7.2f} "
            f"{np.median(cpu):7.2f} {np.percentile(cpu, 95):7.2f} {np.mean([r['setup'] for r in rows]):6.2f} "
            f"{np.median([r['asked'] for r in rows]):5.1f} {np.median([r['confirmed'] for r in rows]):5.1f} "
            f"{np.median([r['preferred'] for r in rows]):5.1f}")


HEADER = (f"{'action':<12} {'part':<9} {'runs':>4} {'success':>8} {'checker':>8} {'false':>6} {'acted':>6} "
          f"{'refus':>6} {'plan s':>7} {'p95 s':>7} {'max s':>7} {'cpu s':>7} {'cpu p95':>7} {'setup':>6} "
          f"{'asked':>5} {'conf':>5} {'pref':>5}\n"
          f"{'':<12} {'':<9} {'':>4} {'':>8} {'':>8} {'done':>6} {'failed':>6} {'ed':>6} {'median':>7} "
          f"{'':>7} {'':>7} {'median':>7} {'':>7} {'':>6} {'med':>5} {'med':>5} {'med':>5}")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=6, help="scenes per demonstration (default 6)")
    ap.add_argument("--part", choices=("both", "tuning", "held-out", "fresh", "fresh2", "fresh3", "fresh4"), default="both",
                    help="both: tuning and held-out; fresh, fresh2, fresh3, fresh4: the held-out demos in newer scene seeds")
    ap.add_argument("--actions", default=",".join(CHECKS), help="comma-separated actions (default: all five)")
    ap.add_argument("--demos", default=None, help="comma-separated demo indices (default: the part's)")
    ap.add_argument("--ask", type=int, default=None,
                    help="keep only the first N confirmed patterns confirmed, the rest as soft preferences")
    ap.add_argument("--verbose", action="store_true", help="say why each failure failed")
    ap.add_argument("--each", action="store_true", help="with --verbose: a line with the times of every run too")
    ap.add_argument("--budget", type=float, default=None, help="CPU seconds of planning (default: the agent's)")
    ap.add_argument("--wait-cap", type=float, default=None,
                    help="wall-clock seconds of planning at most (default: the agent's, 4 times the budget)")
    ap.add_argument("--no-checker-matrix", action="store_true")
    args = ap.parse_args()
    demos = realdata.load()
    budget = {k: v for k, v in (("time_budget_s", args.budget), ("wait_cap_s", args.wait_cap)) if v is not None}
    print(f"bench/perform.py, {_load()} at start, {os.cpu_count()} cores")
    if not args.no_checker_matrix:
        print("checkers on the real recordings (rows: action recorded; columns: checker):")
        m = checker_matrix(demos)
        print(f"{'':<12}" + "".join(f"{n[5:]:>8}" for n in CHECKS))
        for a, row in m.items():
            print(f"{a:<12}" + "".join(f"{row[n]:8.2f}" for n in CHECKS))
    parts = {"tuning": (TUNING_DEMOS, 0), "held-out": (HELD_OUT_DEMOS, HELD_OUT_SEED),
             "fresh": (HELD_OUT_DEMOS, FRESH_SEED), "fresh2": (HELD_OUT_DEMOS, FRESH2_SEED),
             "fresh3": (HELD_OUT_DEMOS, FRESH3_SEED), "fresh4": (HELD_OUT_DEMOS, FRESH4_SEED)}
    chosen = ["tuning", "held-out"] if args.part == "both" else [args.part]
    print(HEADER, flush=True)
    totals: dict[str, list] = {}
    with World() as world:
        for action in args.actions.split(","):
            for part in chosen:
                indices, seed0 = parts[part]
                if args.demos is not None:
                    indices = tuple(int(i) for i in args.demos.split(","))
                rows = run_part(world, demos, action, indices, seed0, args.scenes, args.ask,
                                "each" if args.each and args.verbose else args.verbose, budget)
                totals.setdefault(part, []).extend(rows)
                print(f"{action:<12} {part:<9} {summary(rows)}   {_load()}", flush=True)
        for part, rows in totals.items():
            print(f"{'all':<12} {part:<9} {summary(rows)}   {_load()}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
