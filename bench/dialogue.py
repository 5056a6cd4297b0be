"""Dialogue latency: from a user's typed turn to the agent's reply, over real zenoh on loopback.

The embedded stack (agent.app.open_agent on one zenoh session, listening on loopback) and a
client session connected to it (agent.client). Each lesson is the
paper's: request -> demonstration -> "yes" to four questions -> "that's enough questions".
Lessons teach around, toward, away from, next to and past (one synthetic 'around' recording
each, the relation does not matter for timing) with different block pairs; every five lessons
the agent restarts on a fresh store so every request is a new concept. The main run has no
performer (perform=False: the dialogue alone); a shorter run performs (pybullet) after
"that's enough questions", timed as its own turn type.

    .venv/bin/python bench/dialogue.py [--lessons 10] [--perform-lessons 2]
"""

from __future__ import annotations

import argparse
import logging
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import zenoh

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agent.app import open_agent  # noqa: E402
from agent.bus.config import free_port, loopback_config  # noqa: E402
from agent.client import Client, Conversation  # noqa: E402
from agent.core import synthetic  # noqa: E402
from sim.capture import demo_message  # noqa: E402

ACTIONS = ("around", "toward", "away from", "next to", "past")
PAIRS = (("red", "green"), ("blue", "green"), ("red", "blue"), ("green", "blue"), ("blue", "red"))
TARGET_MEDIAN_S = 0.050


def lesson(client: Conversation, action: str, theme: str, landmark: str, times: dict[str, list[float]]) -> float:
    """One whole lesson; appends each turn's latency (s) under its type; the lesson's duration."""
    def timed(kind: str, fn, arg):
        t0 = time.perf_counter()
        turns = fn(arg)
        times.setdefault(kind, []).append(time.perf_counter() - t0)
        return turns

    t0 = time.perf_counter()
    (ask,) = timed("request", client.say, f"move the {theme} block {action} the {landmark} block")
    if ask.act.value != "ask_demo":
        raise RuntimeError(f"expected ask_demo, got {ask.act.value}: {ask.text}")
    turns = timed("demo", client.show, demo_message(synthetic.around(theme, landmark, clockwise=True, wobble=0.25)))
    for _ in range(4):
        if turns[-1].act.value != "ask_confirm":
            raise RuntimeError(f"expected a question, got {turns[-1].act.value}: {turns[-1].text}")
        turns = timed("answer", client.say, "yes")
    turns = timed("enough", client.say, "that's enough questions")
    if turns[-1].expects.value != "utterance":
        raise RuntimeError(f"lesson did not end: {turns[-1].text}")
    return time.perf_counter() - t0


def run(n_lessons: int, perform: bool) -> tuple[dict[str, list[float]], list[float]]:
    times: dict[str, list[float]] = {}
    lessons: list[float] = []
    done = 0
    while done < n_lessons:
        with tempfile.TemporaryDirectory() as tmp:
            ep = f"tcp/127.0.0.1:{free_port()}"
            with open_agent(loopback_config(listen=[ep]), store_path=Path(tmp) / "concepts.db", with_sim=False,
                            perform=perform, instance="bench"), \
                    zenoh.open(loopback_config(connect=[ep])) as session, \
                    Client(session, timeout_s=60).conversation() as client:
                for i in range(min(len(ACTIONS), n_lessons - done)):
                    theme, landmark = PAIRS[(done + i) % len(PAIRS)]
                    lessons.append(lesson(client, ACTIONS[i], theme, landmark, times))
                done += min(len(ACTIONS), n_lessons - done)
    return times, lessons


def report(title: str, times: dict[str, list[float]], lessons: list[float]) -> None:
    print(f"{title}: {len(lessons)} lessons, {sum(len(v) for v in times.values())} turns")
    print(f"  {'turn':<8} {'n':>4} {'median ms':>10} {'p95 ms':>8} {'max ms':>8}")
    for kind in ("request", "demo", "answer", "enough"):
        v = np.array(times.get(kind, [])) * 1000
        if v.size:
            print(f"  {kind:<8} {v.size:>4} {np.median(v):>10.1f} {np.percentile(v, 95):>8.1f} {v.max():>8.1f}")
    everything = [t for k, v in times.items() for t in v]
    print(f"  all turns median {statistics.median(everything) * 1000:.1f} ms"
          f" (target < {TARGET_MEDIAN_S * 1000:.0f} ms: {'met' if statistics.median(everything) < TARGET_MEDIAN_S else 'NOT met'})")
    print(f"  whole lesson median {statistics.median(lessons) * 1000:.0f} ms, max {max(lessons) * 1000:.0f} ms")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lessons", type=int, default=10, help="lessons without performing (default %(default)s)")
    ap.add_argument("--perform-lessons", type=int, default=2, help="lessons that perform at the end (default %(default)s)")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    report("dialogue only (perform=False)", *run(args.lessons, perform=False))
    if args.perform_lessons > 0:
        report("with performing (pybullet)", *run(args.perform_lessons, perform=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
