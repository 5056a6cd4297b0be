"""Teaching from demonstrations in styles the recordings lack: questions and recognition.

The 40 development recordings are one lab's people sliding blocks their way: around stops
4-92 degrees short of a full circle, past passes close by, next to comes straight in. People
who teach this agent elsewhere (with a mouse on the web page, a tracker of their own, typed
moves) show the same actions in other styles. This bench makes such demonstrations from a
geometric description of each style, the way a hand and a tracker would record it (the hand
speeds up and slows down, at a pace drawn per demonstration; the tracker's jitter on every
frame; the whole table at a random turn; the landmark anywhere; orientations or none), and
prints for each action and style:

- questions per lesson from one styled demonstration, the teacher answering from the real
  recordings of the action (agent.teacher.TruthfulTeacher: what the person means does not
  change with the way they show it);
- how many of the styled demonstrations the concepts learned from the real recordings accept
  (each concept alone, agent.core.learner.recognize; and among known concepts, one of each
  other action, as bench/teach.py judges);
- how many of the real recordings the concepts learned from the styled ones accept, of their
  own action and of the others.

No style was looked at while the learner, the question policy or the recogniser were tuned.

    .venv/bin/python bench/styled.py [--per-style N] [--seed S]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from agent import realdata  # noqa: E402
from agent.core.concepts import Demonstration  # noqa: E402
from teach import Judge, by_action, lesson, rates  # noqa: E402

BLOCK = realdata.REAL_BLOCK_SIZE
FPS = realdata.FPS


@dataclass(frozen=True)
class Styled:
    """A styled demonstration, with the attributes bench/teach.py's Judge reads of a recording."""

    action: str
    style: str
    index: int
    demo: Demonstration
    session: str = "styled"

    @property
    def selector(self) -> str:
        return f"{self.action}:{self.style}:{self.index}"


def _polyline(points: np.ndarray, n: int) -> np.ndarray:
    """n points along a polyline (blocks), equally spaced in arc length."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.linspace(0.0, cum[-1], n)
    return np.stack([np.interp(s, cum, points[:, k]) for k in range(2)], axis=1)


# Each style: a path of the theme relative to the landmark (in blocks, landmark at the origin, the
# table as the style's author drew it), dense enough to be a polyline. rng draws its sizes.

def _arc(rng, sweep_deg, rx=None, ry=None, wobble=0.0):
    rx = rx or rng.uniform(2.0, 3.0)
    ry = ry or rx
    sign = rng.choice([-1.0, 1.0])
    a0 = rng.uniform(0, 2 * math.pi)
    a = a0 + sign * np.radians(sweep_deg) * np.linspace(0, 1, 400)
    r = 1.0 + wobble * np.sin(np.linspace(0, 2 * math.pi * 2.7, 400) + rng.uniform(0, 6.3))
    return np.stack([rx * r * np.cos(a), ry * r * np.sin(a)], axis=1)


def around_circle(rng):
    return _arc(rng, rng.uniform(350, 365))


def around_three_quarters(rng):
    return _arc(rng, rng.uniform(260, 300), wobble=0.06)


def around_ellipse(rng):
    rx = rng.uniform(1.8, 2.3)
    return _arc(rng, rng.uniform(330, 360), rx=rx, ry=rx * rng.uniform(1.4, 1.8))


def around_square(rng):
    h = rng.uniform(2.0, 2.8)
    corners = np.array([[h, -h], [h, h], [-h, h], [-h, -h], [h, -h]]) * rng.choice([-1.0, 1.0], size=2)
    k = rng.integers(4)
    corners = np.roll(corners[:-1], -k, axis=0)
    start = (corners[0] + corners[1]) / 2
    return np.vstack([start, corners[1:], corners[:1], start])


def _radial(rng, r0, r1):
    """A straight slide along a ray from the landmark, from a distance drawn in r0 to one in r1."""
    a = rng.uniform(0, 2 * math.pi)
    u = np.array([math.cos(a), math.sin(a)])
    return np.stack([u * rng.uniform(*r0), u * rng.uniform(*r1)])


def _radial_curved(rng, r0, r1):
    """The same with the ray bending 0.3-0.6 radians either way on the way."""
    a = rng.uniform(0, 2 * math.pi)
    bend = rng.uniform(0.3, 0.6) * rng.choice([-1.0, 1.0])
    t = np.linspace(0, 1, 200)
    r = (1 - t) * rng.uniform(*r0) + t * rng.uniform(*r1)
    return np.stack([r * np.cos(a + bend * t), r * np.sin(a + bend * t)], axis=1)


def toward_straight(rng):
    return _radial(rng, (5.0, 9.0), (1.6, 2.6))


def toward_curved(rng):
    return _radial_curved(rng, (5.0, 8.0), (1.6, 2.6))


def away_straight(rng):
    return _radial(rng, (1.2, 2.0), (5.0, 9.0))


def away_curved(rng):
    return _radial_curved(rng, (1.2, 2.0), (5.0, 8.0))


def next_straight(rng):
    side = rng.integers(4) * math.pi / 2  # the landmark is square and set square to the table here
    u = np.array([math.cos(side), math.sin(side)])
    return np.stack([u * rng.uniform(5.0, 8.0), u * rng.uniform(1.02, 1.12)])


def next_from_a_diagonal(rng):
    side = rng.integers(4) * math.pi / 2
    u = np.array([math.cos(side), math.sin(side)])
    v = np.array([-u[1], u[0]]) * rng.choice([-1.0, 1.0])
    end = u * rng.uniform(1.02, 1.12)
    return np.stack([u * rng.uniform(4.0, 6.0) + v * rng.uniform(3.0, 5.0), end + u * 1.0, end])


def past_straight(rng):
    a = rng.uniform(0, 2 * math.pi)
    u, v = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
    off, half = rng.uniform(1.5, 3.0) * rng.choice([-1.0, 1.0]), rng.uniform(4.0, 6.0)
    return np.stack([v * off - u * half, v * off + u * half])


def past_bowed(rng):
    a = rng.uniform(0, 2 * math.pi)
    u, v = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
    sign, half = rng.choice([-1.0, 1.0]), rng.uniform(4.0, 6.0)
    t = np.linspace(-1, 1, 200)[:, None]
    off = sign * (rng.uniform(1.5, 2.2) + rng.uniform(0.8, 1.5) * t ** 2)  # bows away at the ends
    return v * off + u * half * t


STYLES = {
    "SlideAround": {"full circle": around_circle, "three quarters": around_three_quarters,
                    "ellipse": around_ellipse, "square": around_square},
    "SlideToward": {"straight": toward_straight, "curved": toward_curved},
    "SlideAway": {"straight": away_straight, "curved": away_curved},
    "SlideNext": {"straight in": next_straight, "from a diagonal": next_from_a_diagonal},
    "SlidePast": {"straight by": past_straight, "bowed": past_bowed},
}


def record(path_blocks: np.ndarray, rng: np.random.Generator, orientations: bool) -> Demonstration:
    """The path as a hand makes it and a tracker records it: smoothstep pace along the path at
    1.5-3.5 blocks a second, 30 fps, 1 mm of jitter, a short rest at either end, the whole
    table turned at random and the landmark anywhere on it."""
    dense = _polyline(np.asarray(path_blocks, dtype=float), 2000)
    length = float(np.linalg.norm(np.diff(dense, axis=0), axis=1).sum())
    pace = rng.uniform(1.5, 3.5)
    n = max(int(length / pace * FPS * 1.5), 20)  # smoothstep: mean pace two thirds of the peak
    s = np.linspace(0, 1, n)
    s = s * s * (3 - 2 * s)
    idx = s * (dense.shape[0] - 1)
    i = np.minimum(idx.astype(int), dense.shape[0] - 2)
    w = (idx - i)[:, None]
    theme = (1 - w) * dense[i] + w * dense[i + 1]
    rest = int(0.3 * FPS)
    theme = np.vstack([np.repeat(theme[:1], rest, axis=0), theme, np.repeat(theme[-1:], rest, axis=0)])
    turn = rng.uniform(0, 2 * math.pi)
    c, sn = math.cos(turn), math.sin(turn)
    rot = np.array([[c, -sn], [sn, c]])
    origin = rng.uniform(-0.5, 0.5, 2)
    m = theme.shape[0]
    pos = np.zeros((m, 2, 2))
    pos[:, 0] = origin + (theme @ rot.T) * BLOCK
    pos[:, 1] = origin
    pos += rng.normal(0.0, 0.001, pos.shape)
    yaw = None
    if orientations:
        yaw = np.stack([np.full(m, rng.uniform(-math.pi, math.pi)) + np.cumsum(rng.normal(0, 0.002, m)),
                        np.full(m, turn)], axis=1) + rng.normal(0.0, 0.01, (m, 2))
    return Demonstration(t=np.arange(m) / FPS, pos=pos, objects=("theme_block", "landmark_block"),
                         binding={"theme": "theme_block", "landmark": "landmark_block"}, yaw=yaw,
                         block_size=BLOCK, source="bench/styled.py")


def styled_demos(per_style: int, seed: int) -> list[Styled]:
    rng = np.random.default_rng(seed)
    out = []
    for action, styles in STYLES.items():
        for style, make in styles.items():
            for k in range(per_style):
                out.append(Styled(action, style, k, record(make(rng), rng, orientations=bool(k % 2 == 0))))
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--per-style", type=int, default=4, help="demonstrations per action and style (default 4)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    t0 = time.perf_counter()
    real = realdata.load()
    actions, by = by_action(real)
    styled = styled_demos(args.per_style, args.seed)

    print("== questions per lesson from one styled demonstration (teacher: the real recordings of the action)")
    learned, counts = [], defaultdict(list)
    for s in styled:
        concept, n = lesson([s], by[s.action], True, True)
        learned.append(({s.selector}, concept))
        counts[(s.action, s.style)].append(n)
    every = [n for v in counts.values() for n in v]
    print(f"all {len(every)}: median {np.median(every):g} (max {max(every)}, mean {np.mean(every):.1f})")
    for (action, style), v in counts.items():
        print(f"  {action.removeprefix('Slide'):7s} {style:16s} median {np.median(v):g} (max {max(v)})")

    real_concepts = []
    for action in actions:
        for shown in by[action]:
            concept, _ = lesson([shown], [d for d in by[action] if d is not shown], True, True)
            real_concepts.append(({shown.selector}, concept))
    judge = Judge(list(real) + list(styled))

    print("\n== the real recordings' concepts judging the styled demonstrations (rows: style; own action, other actions)")
    for relative in (False, True):
        print(" each concept alone" if not relative else " among known concepts (one of each other action)")
        for action, styles in STYLES.items():
            for style in styles:
                demos = [s for s in styled if s.action == action and s.style == style]
                m = judge.matrix(real_concepts, demos, actions, relative=relative)
                row = m[actions.index(action)]
                own = row[actions.index(action)]
                others = np.nanmean([row[k] for k in range(len(actions)) if k != actions.index(action)])
                print(f"  {action.removeprefix('Slide'):7s} {style:16s} own {own:.2f}  others {others:.2f}")
        m = judge.matrix(real_concepts, styled, actions, relative=relative)
        own, other = rates(m)
        print(f"  all styled: own action {own:.2f}, other actions {other:.2f}")

    print("\n== the styled demonstrations' concepts judging the real recordings (own action, other actions)")
    for relative in (False, True):
        m = judge.matrix(learned, real, actions, relative=relative)
        own, other = rates(m)
        label = "each concept alone" if not relative else "among known concepts"
        print(f" {label}: own action {own:.2f}, other actions {other:.2f}; per action own: "
              + ", ".join(f"{a.removeprefix('Slide')} {m[k, k]:.2f}" for k, a in enumerate(actions)))
    print(f"\n{time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
