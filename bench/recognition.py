"""Recognition over the real development set: a concept learned from one demonstration
of each action (truthful answers), then which of the other demonstrations it recognises.

    .venv/bin/python bench/recognition.py [--demo-index 0]

Prints the confusion matrix (rows: concept learned, columns: action of the demos, cells:
fraction recognised as an instance), by each concept alone and among the five learned
concepts (of two that fit, the more specific), and the mining time for 10 demos x 300 frames x 4 objects.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agent import realdata  # noqa: E402
from agent.core.concepts import Demonstration  # noqa: E402
from agent.core.learner import finish, recognize, recognize_among, start_lesson, teach  # noqa: E402
from agent.teacher import TruthfulTeacher  # noqa: E402

TL = ("theme", "landmark")


def confusion(index: int) -> tuple[list[str], np.ndarray, np.ndarray]:
    demos = realdata.load()
    actions = sorted({d.action for d in demos})
    m = np.zeros((len(actions), len(actions)))
    concepts = []
    shown_all = []
    for i, action in enumerate(actions):
        mine = realdata.select(demos, action)
        shown = mine[index % len(mine)]
        teacher = TruthfulTeacher.from_demos([d.demo for d in mine if d is not shown], TL)
        lesson = start_lesson([shown.demo], TL)
        teach(lesson, teacher.all)
        concept = finish(lesson, action)
        concepts.append(concept)
        shown_all.append(shown)
        for j, other in enumerate(actions):
            rest = [d for d in realdata.select(demos, other) if d is not shown]
            m[i, j] = np.mean([recognize(concept, d.demo).is_instance for d in rest])
    # among the known concepts (recognize_among: of two that fit, the more specific), and
    # classification: each other demo goes to the concept that fits it best (an instance
    # among them first; then the larger score, and the larger agreement)
    r = np.zeros((len(actions), len(actions)))
    c = np.zeros((len(actions), len(actions)))
    for j, other in enumerate(actions):
        rest = [d for d in realdata.select(demos, other) if d not in shown_all]
        for d in rest:
            recs = recognize_among(concepts, d.demo)
            r[:, j] += np.array([x.is_instance for x in recs], dtype=float) / len(rest)
            best = max(range(len(recs)), key=lambda i: (recs[i].is_instance, recs[i].fits, recs[i].score,
                                                         recs[i].agreement))
            c[best, j] += 1 / len(rest)
    return actions, m, r, c


def mining_time(rng: np.random.Generator) -> float:
    demos = []
    for k in range(10):
        steps = rng.normal(0, 0.004, (300, 4, 2))
        steps[:, 0] += 0.003  # one block slides east, the others jitter
        pos = np.cumsum(steps, axis=0)
        demos.append(Demonstration(t=np.arange(300) / 30, pos=pos, objects=("a", "b", "c", "d"),
                                   binding={"theme": "a", "landmark": "b"}, block_size=0.05))
    t0 = time.perf_counter()
    start_lesson(demos, TL)
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--demo-index", type=int, default=0, help="which demonstration of each action is taught")
    args = ap.parse_args()
    actions, m, r, c = confusion(args.demo_index)
    short = [a.replace("Slide", "") for a in actions]
    for title, x in (("recognised as instance by each concept alone", m),
                     ("recognised as instance among the five known concepts (recognize_among)", r)):
        print(f"{title} (rows: concept taught from one demo; cols: other demos of each action)")
        print(f"{'':>8} " + " ".join(f"{s:>7}" for s in short))
        for s, row in zip(short, x):
            print(f"{s:>8} " + " ".join(f"{v:7.2f}" for v in row))
        diag = np.diag(x).mean()
        off = (x.sum() - np.trace(x)) / (x.size - len(x))
        print(f"mean own-action recognition {diag:.2f}, mean other-action recognition {off:.2f}\n")
    print("\nclassified as the best-fitting concept (rows: concept, cols: true action of the demo)")
    print(f"{'':>8} " + " ".join(f"{s:>7}" for s in short))
    for s, row in zip(short, c):
        print(f"{s:>8} " + " ".join(f"{v:7.2f}" for v in row))
    print(f"accuracy {np.trace(c) / len(actions):.2f}")
    print(f"mining 10 demos x 300 frames x 4 objects: {mining_time(np.random.default_rng(0)):.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
