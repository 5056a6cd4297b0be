"""Performing "between" two blocks in new scenes: does the mover end between them?

A concept with two grounds (roles landmark and landmark2: "move the blue block between the red
block and the green block") is learned from one synthetic demonstration (agent.core.synthetic.between)
with a truthful teacher whose evidence is ten other between-demonstrations with the blocks and the
start anywhere (synthetic.betweens), then performed by agent.perform.perform in pybullet in new
scenes: the three blocks anywhere on the table at any rotation, and 0-2 other blocks anywhere
(clutter). The checker is written from what a person watching would call "between", not from the
learned patterns: the mover ends 0.2-0.8 of the way from one block to the other and within one
block of the line through them.

The scene seeds of `--part tuning` (from 0) were looked at while the planner's two-ground starts
were written; `--part held-out` (from HELD_OUT_SEED) were not.

    .venv/bin/python bench/between.py [--scenes 20] [--part tuning|held-out|both]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agent.core import synthetic  # noqa: E402
from agent.core.learner import demo_series, finish, start_lesson, teach, truthful_answer  # noqa: E402
from agent.perform import perform  # noqa: E402
from sim.scene import PALETTE, random_scene  # noqa: E402

ROLES = ("theme", "landmark", "landmark2")
BINDING = {"theme": "blue", "landmark": "red", "landmark2": "green"}
HELD_OUT_SEED = 1000
TEACHER_SEED = 11


def concept():
    """The concept a truthful teacher teaches from one demonstration (its answers from ten others)."""
    shown = [demo_series(d, ROLES) for d in synthetic.betweens(np.random.default_rng(TEACHER_SEED), 10)]

    def teacher(patterns):
        if len(patterns) == 1:
            return truthful_answer(patterns[0], shown)
        return [p for p in patterns if not truthful_answer(p, shown)]

    lesson = start_lesson([synthetic.between()], ROLES)
    asked = teach(lesson, teacher)
    return finish(lesson, "between"), len(asked)


def ends_between(execution, block: float) -> tuple[bool, float, float]:
    """The checker: (between, how far along from the first block to the second, blocks off the line)."""
    at = {o: execution.pos[-1, execution.objects.index(o), :2] / block for o in BINDING.values()}
    a, b, end = at["red"], at["green"], at["blue"]
    d = b - a
    along = float(np.dot(end - a, d) / np.dot(d, d))
    off = float(abs(d[0] * (end - a)[1] - d[1] * (end - a)[0]) / np.linalg.norm(d))
    return 0.2 <= along <= 0.8 and off < 1.0, along, off


def run(part: str, first_seed: int, n: int, learned, world, verbose: bool) -> None:
    others = [c for c in PALETTE if c not in BINDING.values()]
    counts = {"between": 0, "elsewhere": 0, "refused": 0}
    cpu = []
    for k in range(n):
        rng = np.random.default_rng(first_seed + k)
        extra = list(rng.choice(others, size=int(rng.integers(0, 3)), replace=False))
        scene = random_scene(rng, 3 + len(extra), random_yaw=True, colours=list(BINDING.values()) + extra,
                             min_gap=0.1)
        res = perform(learned, scene, BINDING, world, rng=np.random.default_rng(k))
        cpu.append(res.planning_cpu_s)
        if res.execution is None:
            counts["refused"] += 1
            verdict = "refused"
        else:
            good, along, off = ends_between(res.execution, scene.block_size)
            counts["between" if good else "elsewhere"] += 1
            verdict = f"{'between  ' if good else 'elsewhere'} along {along:.2f}, {off:.1f} blocks off the line"
        if verbose:
            print(f"  seed {first_seed + k} (+{len(extra)} blocks): {verdict}: {res.message[:100]}")
    print(f"{part}: {n} scenes: ends between {counts['between']} ({counts['between'] / n:.2f}), "
          f"acted and ended elsewhere {counts['elsewhere']}, refused {counts['refused']}; "
          f"planning CPU median {np.median(cpu):.2f} s, p95 {np.percentile(cpu, 95):.2f} s")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=20)
    ap.add_argument("--part", choices=("tuning", "held-out", "both"), default="both")
    ap.add_argument("--verbose", action="store_true")
    args = ap.parse_args(argv)
    from sim.world import World

    t0 = time.perf_counter()
    learned, asked = concept()
    print(f"learned from one demonstration with {asked} questions; confirmed: "
          f"{len(learned.confirmed)} patterns; load average {os.getloadavg()[0]:.1f}")
    with World() as world:
        if args.part in ("tuning", "both"):
            run("tuning", 0, args.scenes, learned, world, args.verbose)
        if args.part in ("held-out", "both"):
            run("held-out", HELD_OUT_SEED, args.scenes, learned, world, args.verbose)
    print(f"({time.perf_counter() - t0:.0f} s, load average {os.getloadavg()[0]:.1f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
