"""Does the simulator child's lower priority (agent.sim_process.NICE) slow performing on a loaded machine?

`showme run` runs the simulator peer's physics in a child process (agent.sim_process) that
lowers its priority with os.nice. Every performance waits for that physics (sim/execute), and
so does a person dragging a block on the page. A nice level is machine-wide: on a machine whose
cores are busy with other work, a niced child gets a smaller share than every other process,
not only less than the agent's.

This starts two simulator children on one loopback bus in one run, one at each of two nice
levels (default 0 and 5), learns "around" from a real demonstration (bench/perform.py's learn:
the truthful teacher), and performs it in the same new scenes (sim.scene.task_scene, any
rotation, clutter) through each child in turn (alternating which goes first, so the machine's
drifting load weighs on both alike). For each it prints the median and p95 of the physics'
wall-clock seconds (sim/execute, as the agent waits for it) and of the child's CPU seconds in
those calls (from /proc), their ratio (wall / CPU: 1 when the child got a core whenever it
wanted one), and the whole performance's wall seconds; the load average goes with the figures.

    .venv/bin/python bench/sim_nice.py [--scenes 8] [--nice 0,5] [--action SlideAround]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import zenoh

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from agent import realdata  # noqa: E402
from agent.bus.config import free_port, loopback_config  # noqa: E402
from agent.bus.keys import Keys  # noqa: E402
from agent.perform import perform  # noqa: E402
from agent.sim_process import SimProcess, child_settings  # noqa: E402
from perform import HELD_OUT_DEMOS, learn  # noqa: E402
from sim.remote import RemoteWorld  # noqa: E402
from sim.scene import task_scene  # noqa: E402

SEED0 = 900_000
"""Scene seeds of this bench (apart from bench/perform.py's parts: FRESH4_SEED is 500_000)."""


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of process `pid` so far."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class TimedWorld:
    """A RemoteWorld whose execute calls are timed: wall seconds and the child's CPU seconds."""

    def __init__(self, world: RemoteWorld, pid: int) -> None:
        self.world, self.pid = world, pid
        self.wall = self.cpu = 0.0

    def reset(self, scene):
        return self.world.reset(scene)

    def state(self):
        return self.world.state()

    def execute(self, steps):
        c0, t0 = cpu_s(self.pid), time.perf_counter()
        try:
            return self.world.execute(steps)
        finally:
            self.wall += time.perf_counter() - t0
            self.cpu += cpu_s(self.pid) - c0


def load() -> str:
    return "load {:.1f}/{:.1f}/{:.1f}".format(*os.getloadavg())


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=8)
    ap.add_argument("--nice", default="0,5", help="comma-separated nice levels of the children (default 0,5)")
    ap.add_argument("--action", default="SlideAround")
    args = ap.parse_args()
    levels = [int(n) for n in args.nice.split(",")]
    print(f"bench/sim_nice.py, {load()} at start, {os.cpu_count()} cores", flush=True)
    concept, shown, _ = learn(realdata.load(), args.action, HELD_OUT_DEMOS[0])
    conf = loopback_config(listen=[f"tcp/127.0.0.1:{free_port()}"])
    rows: dict[int, list[tuple[float, float, float]]] = {n: [] for n in levels}
    with zenoh.open(conf) as session:
        children = {n: SimProcess(child_settings(conf, keys_root=f"bench_nice{n}", scene=None, instance=f"nice{n}",
                                                 nice=n)).start() for n in levels}
        try:
            for k in range(args.scenes):
                order = levels if k % 2 == 0 else levels[::-1]
                for n in order:
                    rng = np.random.default_rng(SEED0 + k)
                    scene, a, b = task_scene(rng)
                    world = TimedWorld(RemoteWorld(session, Keys(f"bench_nice{n}")), children[n].pid)
                    t0 = time.perf_counter()
                    result = perform(concept, scene, {"theme": a, "landmark": b}, world, rng)
                    total = time.perf_counter() - t0
                    rows[n].append((world.wall, world.cpu, total))
                    print(f"  scene {k} nice {n}: physics wall {world.wall:.2f} s cpu {world.cpu:.2f} s, "
                          f"performance {total:.2f} s, {'done' if result.ok else 'not done'}   {load()}", flush=True)
        finally:
            for child in children.values():
                child.close()
    print(f"{'nice':>4} {'runs':>4} {'physics wall s':>15} {'p95':>6} {'child cpu s':>12} {'p95':>6} "
          f"{'wall/cpu':>9} {'perform s':>10} {'p95':>6}")
    for n in levels:
        w, c, t = (np.array(col) for col in zip(*rows[n]))
        print(f"{n:4d} {len(w):4d} {np.median(w):15.2f} {np.percentile(w, 95):6.2f} {np.median(c):12.2f} "
              f"{np.percentile(c, 95):6.2f} {np.median(w / np.maximum(c, 1e-3)):9.2f} {np.median(t):10.2f} "
              f"{np.percentile(t, 95):6.2f}")
    if len(levels) == 2:
        (a, ra), (b, rb) = ((n, np.array(rows[n])) for n in levels)
        print(f"physics wall ratio nice {b} / nice {a} (median of per-scene ratios): "
              f"{np.median(rb[:, 0] / np.maximum(ra[:, 0], 1e-3)):.2f}; performance: "
              f"{np.median(rb[:, 2] / np.maximum(ra[:, 2], 1e-3)):.2f}   {load()} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
