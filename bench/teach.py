"""Teaching from one demonstration (and from two): questions per lesson and recognition.

For each of the 40 real development demonstrations: a lesson from it alone, answered by the
shipped truthful teacher (agent.teacher: yes when the pattern holds on at least 80% of the
other recordings of the action), then the concept judges every other demonstration. Printed:

- questions per lesson (median, max) per action, and the paper's scenario (one synthetic
  clockwise demonstration) with its first question;
- the acceptance matrix of recognition (rows: the true action of a demonstration, columns:
  the action of the concept learned from another demonstration) with its diagonal and
  off-diagonal rates, judged among known concepts (agent.core.learner.recognize_among: the
  agent knows one concept of each other action, and of two that fit, the more specific keeps
  the demo; expected over which concept of each action it knows), and the two rates of each
  concept alone (its own verdict, learner.recognize);
- the same for concepts taught from two demonstrations of the action ("here is another
  one"): every pair of consecutive demonstrations of a session;
- the held-out part: Session2's recordings were never looked at while the question policy
  and the recogniser were tuned; their lessons and their acceptance matrix among themselves
  are printed apart;
- with --perturbed, questions per lesson when every recording is changed the way an unseen
  setup changes it (PERTURBATIONS: the whole table turned by a random angle, mirrored, more
  tracker jitter, half the frame rate, no orientations, half the speed), the teacher judging
  the changed recordings too.

    .venv/bin/python bench/teach.py [--no-group] [--all-patterns] [--calibrate] [--perturbed]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agent import realdata  # noqa: E402
from agent.core import preprocess, synthetic  # noqa: E402
from agent.core.learner import (PREFERRED_AGREEMENT, RECOGNITION_MARGIN, RECOGNITION_TOLERANCE,  # noqa: E402
                                SWEEP_FACTOR, SWEEP_FLOOR, fraction_ok, finish, held_fractions, more_specific,
                                start_lesson, sweep_agrees, sweep_of, taught_sweep, teach)
from agent.core.patterns import demo_series, scaled_params, turned  # noqa: E402
from agent.teacher import TruthfulTeacher  # noqa: E402

TL = ("theme", "landmark")
HELD_OUT = "Session2"
"""Recordings of this session were kept out of all tuning."""


def by_action(demos):
    """The actions (sorted) and the demonstrations of each, in their order."""
    by = defaultdict(list)
    for d in demos:
        by[d.action].append(d)
    return sorted(by), by


def lesson(shown, others, group: bool, decisive: bool):
    teacher = TruthfulTeacher.from_demos([d.demo for d in others], TL)
    les = start_lesson([d.demo for d in shown], TL, decisive=decisive)
    teach(les, teacher.all, group=group)
    return finish(les, shown[0].action), les.queue.n_asked  # "which part is wrong?" is a question too


class Judge:
    """Recognition of every demonstration by every concept, with the fractions computed once
    so that the recogniser's two numbers (agent.core.learner.RECOGNITION_TOLERANCE and
    PREFERRED_AGREEMENT) can be swept."""

    def __init__(self, demos):
        self.demos = {d.selector: d.demo for d in demos}
        self.by_selector = {d.selector: d for d in demos}
        self.series_cache = {}
        self.cache = {}
        self.sweeps = {}

    def series(self, selector, factor):
        key = (selector, round(factor, 6))
        if key not in self.series_cache:
            self.series_cache[key] = demo_series(self.demos[selector], TL, params=scaled_params(None, factor))
        return self.series_cache[key]

    def fractions(self, concept, d, margin=RECOGNITION_MARGIN):
        key = (id(concept), d.selector, margin)
        if key not in self.cache:
            self.cache[key] = held_fractions(concept, d.demo, margin, series=lambda f: self.series(d.selector, f))
        return self.cache[key]

    def accepts(self, concept, d, tolerance=RECOGNITION_TOLERANCE, agreement=PREFERRED_AGREEMENT, slack=0,
                punctual_only=True, margin=RECOGNITION_MARGIN, sweep=(SWEEP_FACTOR, SWEEP_FLOOR)):
        conf, pref = self.fractions(concept, d, margin)
        bad = [p for p, f in conf if not fraction_ok(p, f, tolerance)]
        if not conf or len(bad) > slack or (punctual_only and any(p.template in ("always", "step") for p in bad)):
            return False
        if sweep is not None:
            if d.selector not in self.sweeps:
                self.sweeps[d.selector] = sweep_of(d.demo)
            if not sweep_agrees(taught_sweep(concept), self.sweeps[d.selector], *sweep):
                return False
        return not pref or np.mean([fraction_ok(p, f, tolerance) for p, f in pref]) >= agreement - 1e-9

    def beats(self, other, concept, d, **kw):
        """Whether `other` (taught_from, concept) takes demo d from `concept` under the relative
        verdict (agent.core.learner.recognize_among): it fits d too and is more specific, judged
        on the two concepts' teaching demonstrations."""
        (theirs, k), (mine, c) = other, concept
        if d.selector in theirs or not self.accepts(k, d, **kw):
            return False
        return more_specific([self.accepts(c, self.by_selector[s], **kw) for s in sorted(theirs)],
                             [self.accepts(k, self.by_selector[s], **kw) for s in sorted(mine)])

    def matrix(self, concepts, demos, actions, relative=False, **kw):
        """Rows: true action of the judged demo; columns: action of the concept; cells: the
        fraction of (concept, demo) pairs accepted, a concept never judging its own demos.

        With `relative`, the concept judges among known concepts (recognize_among): the agent
        knows one concept of each other action, drawn from `concepts` (those not taught from
        the judged demo), and a pair counts by the expected acceptance over those draws: the
        concept's own verdict times, for each other action, the fraction of its concepts that
        do not take the demo from it."""
        by_action = defaultdict(list)
        for tc in concepts:
            by_action[tc[1].name].append(tc)
        hit, n = np.zeros((len(actions),) * 2), np.zeros((len(actions),) * 2)
        for taught_from, concept in concepts:
            col = actions.index(concept.name)
            for d in demos:
                if d.selector in taught_from:
                    continue
                row = actions.index(d.action)
                p = float(self.accepts(concept, d, **kw))
                if p and relative:
                    for name, known in by_action.items():
                        known = [tc for tc in known if d.selector not in tc[0]]
                        if name != concept.name and known:
                            p *= 1 - np.mean([self.beats(tc, (taught_from, concept), d, **kw) for tc in known])
                hit[row, col] += p
                n[row, col] += 1
        return np.divide(hit, n, out=np.full_like(hit, np.nan), where=n > 0)


def _perturbed(demo, kind: str, rng: np.random.Generator):
    """`demo` as an unseen setup might record it (see PERTURBATIONS)."""
    pos, t = np.array(demo.pos, dtype=float), np.array(demo.t, dtype=float)
    yaw = None if demo.yaw is None else np.array(demo.yaw, dtype=float)
    z = demo.z
    centre = pos.reshape(-1, 2).mean(axis=0)
    if kind == "turned":
        return turned(demo, rng.uniform(0.0, 2 * np.pi))
    if kind == "mirrored":
        pos[..., 0] = 2 * centre[0] - pos[..., 0]
        yaw = None if yaw is None else np.pi - yaw
    elif kind == "jitter 4 mm":
        pos = pos + rng.normal(0.0, 0.004, pos.shape)
        yaw = None if yaw is None else yaw + rng.normal(0.0, 0.03, yaw.shape)
    elif kind == "15 fps":
        pos, t = pos[::2], t[::2]
        yaw = None if yaw is None else yaw[::2]
        z = None if z is None else z[::2]
    elif kind == "no orientations":
        yaw = None
    elif kind == "half speed":
        t = 2.0 * t
    elif kind == "slow hand":
        # the same path at a third of the pace, still tracked at the recording's frame rate: three
        # frames for every one, interpolated, with the recording's own jitter drawn again on each
        n = pos.shape[0]
        u = np.linspace(0.0, n - 1.0, 3 * n - 2)
        i = np.minimum(np.floor(u).astype(int), n - 2)
        w = (u - i)[:, None, None]
        smooth = preprocess.smooth_positions(demo, preprocess.Preprocess())
        sigma = preprocess.tracking_noise(demo)[0]
        pos = (1 - w) * smooth[i, :, :2] + w * smooth[i + 1, :, :2] + rng.normal(0.0, sigma, (u.size,) + pos.shape[1:])
        t = t[0] + (t[1] - t[0] if n > 1 else 1 / 30) * np.arange(u.size)
        yaw = None if yaw is None else (1 - w[..., 0]) * yaw[i] + w[..., 0] * yaw[i + 1]
        z = None if z is None else (1 - w[..., 0]) * z[i] + w[..., 0] * z[i + 1]
    return dataclasses.replace(demo, pos=pos, t=t, yaw=yaw, z=z)


PERTURBATIONS = ("turned", "mirrored", "jitter 4 mm", "15 fps", "no orientations", "half speed", "slow hand")
"""How --perturbed changes every recording (the real ones have about 1 mm of jitter at 30 fps).
"half speed" doubles the timestamps (the same frames, a slow hand tracked at 15 fps); "slow
hand" is a third of the pace at the recording's frame rate, with its own jitter on every frame
(kept out of the choice of agent.core.preprocess.Preprocess.slow_pace)."""


def perturbed_counts(demos, actions, group: bool, decisive: bool) -> None:
    """Questions per lesson from each changed recording, answered twice: by the teacher judging
    the other recordings changed the same way (the tracker's noise is in the evidence too), and
    by the teacher judging them as they are (what the person means does not change with the
    tracker: what is left is the question policy's own sensitivity)."""
    print("\nquestions per lesson on changed recordings (one demonstration; the teacher judging the changed "
          "recordings | the recordings as they are)")
    for kind in ("as recorded",) + PERTURBATIONS:
        rng = np.random.default_rng(11)
        changed = [d if kind == "as recorded" else dataclasses.replace(d, demo=_perturbed(d.demo, kind, rng))
                   for d in demos]
        counts, steady = defaultdict(list), defaultdict(list)
        for action in actions:
            mine = [d for d in changed if d.action == action]
            for shown in mine:
                counts[action].append(lesson([shown], [d for d in mine if d is not shown], group, decisive)[1])
                if kind != "as recorded":
                    witnesses = [d for d in demos if d.action == action and d.selector != shown.selector]
                    steady[action].append(lesson([shown], witnesses, group, decisive)[1])
        every = [n for v in counts.values() for n in v]
        line = (f"  {kind:16s} median {np.median(every):g} (max {max(every)}, mean {np.mean(every):.1f}); "
                + ", ".join(f"{a.removeprefix('Slide')} {np.median(counts[a]):g} ({max(counts[a])})" for a in actions))
        if steady:
            same = [n for v in steady.values() for n in v]
            line += f" | median {np.median(same):g} (max {max(same)}, mean {np.mean(same):.1f})"
        print(line)


def rates(m):
    return float(np.nanmean(np.diag(m))), float(np.nanmean(m[~np.eye(len(m), dtype=bool)]))


def report(title, counts, judge, concepts, demos, actions):
    """Questions, then the acceptance matrix among known concepts (the verdict of `recognize`)
    and the rates of each concept alone (its own verdict, no other concept known)."""
    short = [a.replace("Slide", "") for a in actions]
    print(f"\n== {title}")
    allq = [c for v in counts.values() for c in v]
    print("questions per lesson: " + ", ".join(f"{a.replace('Slide', '')} {np.median(v):g} (max {max(v)})"
                                               for a, v in counts.items())
          + f"; all {np.median(allq):g} (max {max(allq)}, mean {np.mean(allq):.1f})")
    matrix = judge.matrix(concepts, demos, actions, relative=True)
    print("acceptance among known concepts, one of each other action (rows: true action; columns: concept)")
    print(f"{'':>8} " + " ".join(f"{s:>7}" for s in short))
    for s, row in zip(short, matrix):
        print(f"{s:>8} " + " ".join(f"{v:7.2f}" for v in row))
    own, other = rates(matrix)
    print(f"accepts its own action {own:.2f}, other actions {other:.2f}")
    alone = judge.matrix(concepts, demos, actions)
    print("each concept alone, its own verdict (rows: true action; columns: concept)")
    print(f"{'':>8} " + " ".join(f"{s:>7}" for s in short))
    for s, row in zip(short, alone):
        print(f"{s:>8} " + " ".join(f"{v:7.2f}" for v in row))
    own, other = rates(alone)
    print(f"each concept alone (its own verdict): own action {own:.2f}, other actions {other:.2f}")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--no-group", action="store_true", help="never ask grouped questions")
    ap.add_argument("--all-patterns", action="store_true",
                    help="ask every pattern above the threshold (the queue before decisiveness)")
    ap.add_argument("--calibrate", action="store_true",
                    help="sweep the recogniser's tolerance and agreement on the tuning part (Session1) and print the grid")
    ap.add_argument("--perturbed", action="store_true",
                    help="also count the questions on recordings turned, mirrored, jittered, thinned, slowed")
    args = ap.parse_args()
    group, decisive = not args.no_group, not args.all_patterns
    t0 = time.perf_counter()
    demos = realdata.load()
    actions, by = by_action(demos)

    paper = start_lesson([synthetic.around(clockwise=True, wobble=0.25, noise=0.0005,
                                           rng=np.random.default_rng(3))], TL, decisive=decisive)
    first = paper.queue.group() if group else []
    first = [m.pattern.key for m in first] or [paper.queue.peek().pattern.key]
    print("paper scenario, first question about: " + "; ".join(first))

    one, counts, held_counts, held = [], defaultdict(list), defaultdict(list), []
    for action in actions:
        for shown in by[action]:
            concept, n = lesson([shown], [d for d in by[action] if d is not shown], group, decisive)
            one.append(({shown.selector}, concept))
            counts[action].append(n)
            if shown.session == HELD_OUT:
                held.append(({shown.selector}, concept))
                held_counts[action].append(n)
    judge = Judge(demos)
    if args.calibrate:
        tune = [d for d in demos if d.session != HELD_OUT]
        tuned = [(t, c) for t, c in one if not (t & {d.selector for d in demos if d.session == HELD_OUT})]
        print("\ncalibration on the tuning part (its lessons judging its demos): tolerance, agreement -> own, other")
        for relative in (True, False):
            for margin in (0.0, 0.05, 0.1):
                for slack, po in ((0, True),) if relative else ((0, True), (1, True)):
                    print(f" {'among known concepts' if relative else 'each concept alone'}: length thresholds "
                          f"{margin:g} either way, {slack} failing confirmed pattern(s) allowed"
                          + (" (punctual only)" if slack else ""))
                    for tol in (0.6, 0.7, 0.8):
                        row = []
                        for agr in (0.0, 0.2, 0.3, 0.4, 0.5, 0.6):
                            own, other = rates(judge.matrix(tuned, tune, actions, relative=relative, tolerance=tol,
                                                            agreement=agr, slack=slack, punctual_only=po, margin=margin))
                            row.append(f"{agr:.1f}: {own:.2f}/{other:.2f}")
                        print(f"  {tol:.1f}  " + "  ".join(row))
        print("\n how far round the landmark (agent.core.learner.SWEEP_FACTOR, SWEEP_FLOOR), at the tolerance and "
              "agreement above: factor, floor (degrees) -> own/other among known concepts | alone")
        for factor in (None, 1.5, 2.0, 2.5, 3.0, 4.0):
            row = []
            for floor in (45, 60, 90, 120, 150):
                kw = {"sweep": None if factor is None else (factor, float(np.radians(floor)))}
                among = rates(judge.matrix(tuned, tune, actions, relative=True, **kw))
                alone = rates(judge.matrix(tuned, tune, actions, **kw))
                row.append(f"{floor}: {among[0]:.2f}/{among[1]:.2f} | {alone[0]:.2f}/{alone[1]:.2f}")
                if factor is None:
                    break
            print(f"  {'none' if factor is None else factor}  " + "  ".join(row))
    report("one demonstration per concept, all 40", counts, judge, one, demos, actions)

    two, counts2 = [], defaultdict(list)
    for action in actions:
        mine = by[action]
        for a, b in zip(mine, mine[1:]):
            if a.session != b.session:
                continue
            concept, n = lesson([a, b], [d for d in mine if d not in (a, b)], group, decisive)
            two.append(({a.selector, b.selector}, concept))
            counts2[action].append(n)
    report("two demonstrations per concept (consecutive pairs of a session)", counts2, judge, two, demos, actions)

    held_demos = [d for d in demos if d.session == HELD_OUT]
    report(f"held out ({HELD_OUT}: lessons from its demos, judged on its demos)", held_counts, judge, held, held_demos,
           actions)
    if args.perturbed:
        perturbed_counts(demos, actions, group, decisive)
    print(f"\n{time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
