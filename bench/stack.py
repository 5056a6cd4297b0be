"""Building a stack in new scenes, judged by an independent checker.

Learn "build a stack" from one synthetic demonstration (four blocks picked up one by one and
each put on the last, agent.core.synthetic.stack) with a truthful teacher (yes when the
pattern holds on at least 80% of six other synthetic stacks of 3 to 5 blocks), then perform
it in N random scenes of 3, 4 and 5 blocks in pybullet DIRECT and judge the executed
trajectory with a checker written from what a stack is, not from the patterns: in the order
the blocks were moved, the first stands on the table and each next one's centre is within
0.25 block (horizontally) of the previous one's and one block (within 0.1) above it.

    .venv/bin/python bench/stack.py [--scenes 20] [--sizes 3,4,5] [--seed 200]

Prints, per size: plans found, executions without a fall or collision, executed trajectories
recognised as the concept, checker passes, planning time (median and max), and the largest
lean (how far, in block sizes, any block of a tower ended from the centre of its bottom block).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from test_stack import is_stack, stack_concept  # noqa: E402  (the tests' learning and independent checker)

from agent.perform import perform  # noqa: E402
from sim.scene import random_scene  # noqa: E402
from sim.world import World  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=20)
    ap.add_argument("--sizes", default="3,4,5")
    ap.add_argument("--seed", type=int, default=200)
    ap.add_argument("--verbose", action="store_true", help="say why each failure failed")
    args = ap.parse_args(argv)
    concept = stack_concept()
    print("confirmed:", ", ".join(p.key for p in concept.confirmed))
    print(f"{'blocks':>6} {'planned':>8} {'executed':>9} {'recognised':>11} {'checker':>8} "
          f"{'plan s (median)':>16} {'plan s (max)':>13} {'lean (max)':>11}")
    with World() as world:
        for n in (int(v) for v in args.sizes.split(",")):
            planned = executed = recognised = checked = 0
            times, leans = [], []
            for k in range(args.scenes):
                seed = args.seed + 1000 * n + k
                scene = random_scene(np.random.default_rng(seed), n)
                t0 = time.perf_counter()
                result = perform(concept, scene, {}, world, np.random.default_rng(seed))
                times.append(result.planning_s)
                planned += bool(result.plan is not None and result.plan.ok)
                ex = result.execution
                why = result.message
                if ex is not None and ex.is_ok:
                    executed += 1
                    recognised += bool(result.recognition and result.recognition.is_instance)
                    order = [ex.objects.index(o) for o in result.plan.order]
                    ok, why = is_stack(ex.pos[-1], ex.z[-1], order, scene.block_size)
                    checked += ok
                    leans.append(float(np.max(np.linalg.norm(ex.pos[-1, order] - ex.pos[-1, order[0]], axis=1)))
                                 / scene.block_size)
                    if ok and not result.ok:
                        why = result.message
                    elif ok:
                        why = ""
                if args.verbose and why:
                    print(f"  {n} blocks, seed {seed}: {why} ({time.perf_counter() - t0:.1f} s)")
            print(f"{n:>6} {planned:>5}/{args.scenes} {executed:>6}/{args.scenes} {recognised:>8}/{args.scenes} "
                  f"{checked:>5}/{args.scenes} {np.median(times):>16.2f} {max(times):>13.2f} "
                  f"{max(leans) if leans else float('nan'):>11.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
