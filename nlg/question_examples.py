"""Clear examples for every question form: for each wording, a demonstration where the true
answer is yes and one where it is no, made from what the words say (a block going round
another clockwise, coming closer, staying put), so that a test can check that each wording
asks about what its feature computes (tests/test_questions.py), and a reader can judge each
wording by looking at the pictures (docs/questions.md, written by bench/questions.py).

A question form is a template, a feature and an operator (with one representative value
for the value templates): the wording of every other value is the same sentence with
another word in it. The red block is the request's theme, the green block its landmark;
positions are in block sizes, the green block starts at the origin.

Forms whose pattern cannot hold on any demonstration after the noise handling are listed in
NEVER with the reason: a qualitative value must last two key frames (preprocess.debounce),
so nothing can change at every step, and such a pattern never reaches the question
threshold.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from agent.core.concepts import Demonstration, Pattern

B = 0.05
"""Block size of the examples (metres), as in the chat scene."""

FPS = 30.0
SPEED = 2.5
"""Block sizes a second along the path, a hand's pace (agent/typed.py)."""

TL = ("theme", "landmark")


@dataclass(frozen=True, slots=True)
class Scenario:
    """One example demonstration and what it shows, in words."""

    name: str
    caption: str
    make: Callable[[], Demonstration]


class _Builder:
    """Blocks moved one phase at a time, each phase eased like a hand (30 fps)."""

    def __init__(self, red=(0.0, -2.5), green=(0.0, 0.0), red_yaw=0.0, green_yaw=0.0):
        self.pos = {"red": np.array(red, float) * B, "green": np.array(green, float) * B}
        self.yaw = {"red": float(red_yaw), "green": float(green_yaw)}
        self.z = {"red": B / 2, "green": B / 2}
        self.frames: list[tuple[dict, dict, dict]] = []
        self._snap(6)

    def _snap(self, n: int = 1) -> None:
        for _ in range(n):
            self.frames.append(({k: v.copy() for k, v in self.pos.items()}, dict(self.yaw), dict(self.z)))

    def slide(self, who: str, *points, turn: float = 0.0, heights: Sequence[float] | None = None) -> "_Builder":
        """`who` slides through `points` (block sizes), turning by `turn` radians on the way;
        `heights` (block sizes above the table, one per point) lift it."""
        path = np.vstack([self.pos[who][None] / B, np.asarray(points, float)]) * B
        zs = None if heights is None else np.concatenate([[self.z[who]], np.asarray(heights, float) * B + B / 2])
        seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
        if zs is not None:
            seg = np.hypot(seg, np.diff(zs))
        arclen = np.concatenate([[0.0], np.cumsum(seg)])
        n = max(12, int(round(arclen[-1] / B / SPEED * FPS)))
        yaw0 = self.yaw[who]
        for k in range(1, n + 1):
            u = k / n
            s = u * u * (3 - 2 * u)
            d = s * arclen[-1]
            self.pos[who] = np.array([np.interp(d, arclen, path[:, 0]), np.interp(d, arclen, path[:, 1])])
            if zs is not None:
                self.z[who] = float(np.interp(d, arclen, zs))
            self.yaw[who] = yaw0 + turn * s
            self._snap()
        return self

    def circle(self, who: str, centre: str, turns: float, radius: float | None = None) -> "_Builder":
        """`who` goes `turns` times round `centre` (negative: clockwise), its distance going
        from where it is to `radius` (block sizes) on the way."""
        c = self.pos[centre] / B
        rel = self.pos[who] / B - c
        r0 = float(np.linalg.norm(rel))
        r1 = r0 if radius is None else radius
        u = np.linspace(0, 1, 73)[1:]
        a = math.atan2(rel[1], rel[0]) + 2 * math.pi * turns * u
        r = r0 + (r1 - r0) * u
        return self.slide(who, *(c + r[:, None] * np.stack([np.cos(a), np.sin(a)], axis=1)))

    def wait(self, seconds: float) -> "_Builder":
        self._snap(int(round(seconds * FPS)))
        return self

    def demo(self, source: str, heights: bool = False) -> Demonstration:
        self._snap(6)
        ids = ("red", "green")
        pos = np.array([[f[0][i] for i in ids] for f in self.frames])
        yaw = np.array([[f[1][i] for i in ids] for f in self.frames])
        z = np.array([[f[2][i] for i in ids] for f in self.frames]) if heights else None
        return Demonstration(t=np.arange(len(self.frames)) / FPS, pos=pos, objects=ids, yaw=yaw, z=z,
                             binding={"theme": "red", "landmark": "green"}, block_size=B,
                             source=f"example:{source}")


SCENARIOS: dict[str, Scenario] = {}


def scenario(name: str, caption: str):
    def add(fn: Callable[[], Demonstration]) -> Callable[[], Demonstration]:
        SCENARIOS[name] = Scenario(name, caption, fn)
        return fn
    return add


@scenario("round_ccw", "The red block goes once round the green block, counterclockwise, 2.5 blocks out.")
def _round_ccw():
    return _Builder().circle("red", "green", 1.0).demo("round_ccw")


@scenario("round_cw", "The red block goes once round the green block, clockwise, 2.5 blocks out.")
def _round_cw():
    return _Builder().circle("red", "green", -1.0).demo("round_cw")


@scenario("toward", "The red block slides from 6 blocks east of the green block to 1.6 blocks east of it.")
def _toward():
    return _Builder(red=(6, 0)).slide("red", (1.6, 0)).demo("toward")


@scenario("toward_next", "The red block slides from 5 blocks east of the green block until it is right next to "
                         "its east side.")
def _toward_next():
    return _Builder(red=(5, 0)).slide("red", (1.1, 0)).demo("toward_next")


@scenario("away", "The red block slides from 1.6 blocks east of the green block to 7 blocks east of it.")
def _away():
    return _Builder(red=(1.6, 0)).slide("red", (7, 0)).demo("away")


@scenario("away_next", "The red block starts right next to the green block's east side and slides 5 blocks away.")
def _away_next():
    return _Builder(red=(1.1, 0)).slide("red", (6, 0)).demo("away_next")


@scenario("past", "The red block slides past the green block, from 4 blocks west to 4 blocks east, 1.5 blocks "
                  "north of it.")
def _past():
    return _Builder(red=(-4, 1.5)).slide("red", (4, 1.5)).demo("past")


@scenario("north", "The red block slides north, from 3 blocks south of the green block to 3 blocks north of it, "
                   "passing 2 blocks east of it.")
def _north():
    return _Builder(red=(2, -3)).slide("red", (2, 3)).demo("north")


@scenario("in_and_out", "The red block comes from 5 blocks east to 1.6 blocks east of the green block, and goes "
                        "back out (a little to the north) to 5 blocks.")
def _in_and_out():
    return _Builder(red=(5, 0)).slide("red", (1.6, 0)).slide("red", (5, 0.6)).demo("in_and_out")


@scenario("corner", "The red block slides 4 blocks east, then 4 blocks north (it turns a corner on its way).")
def _corner():
    return _Builder(red=(-2, -3)).slide("red", (2, -3)).slide("red", (2, 1)).demo("corner")


@scenario("red_then_green", "The red block slides 4 blocks east; then it stays still while the green block "
                            "slides 3 blocks north.")
def _red_then_green():
    return _Builder(red=(-2, -2.5)).slide("red", (2, -2.5)).slide("green", (0, 3)).demo("red_then_green")


@scenario("green_then_red", "The green block slides 3 blocks north while the red block waits; then the red block "
                            "slides 4 blocks east.")
def _green_then_red():
    return _Builder(red=(-2, -2.5)).slide("green", (0, 3)).slide("red", (2, -2.5)).demo("green_then_red")


@scenario("stop_go", "The red block slides 3 blocks east, waits while the green block slides 3 blocks north, "
                     "then slides 3 more blocks east.")
def _stop_go():
    return (_Builder(red=(-4, -2.5)).slide("red", (-1, -2.5)).slide("green", (0, 3)).slide("red", (2, -2.5))
            .demo("stop_go"))


@scenario("green_comes", "The red block stays put; the green block slides from the red block's west, 6 blocks "
                         "away, to 1.6 blocks away.")
def _green_comes():
    return _Builder(red=(6, 0)).slide("green", (4.4, 0)).demo("green_comes")


@scenario("green_leaves", "The red block stays put; the green block slides from 1.6 blocks west of it to 7 "
                          "blocks west of it.")
def _green_leaves():
    return _Builder(red=(1.6, 0)).slide("green", (-5.4, 0)).demo("green_leaves")


@scenario("green_round", "The red block stays put; the green block goes once round it, clockwise, 2.5 blocks out.")
def _green_round():
    return _Builder(red=(0, -2.5)).circle("green", "red", -1.0).demo("green_round")


@scenario("turn_ccw", "The red block slides 4 blocks east toward the green block, turning a quarter turn "
                      "counterclockwise as it goes.")
def _turn_ccw():
    return _Builder(red=(-6, 0)).slide("red", (-2, 0), turn=math.pi / 2 * 0.9).demo("turn_ccw")


@scenario("turn_cw", "The red block slides 4 blocks east toward the green block, turning a quarter turn "
                     "clockwise as it goes.")
def _turn_cw():
    return _Builder(red=(-6, 0)).slide("red", (-2, 0), turn=-math.pi / 2 * 0.9).demo("turn_cw")


@scenario("turn_then_slide", "The red block turns counterclockwise as it slides 3 blocks east, then slides 3 more "
                             "blocks without turning.")
def _turn_then_slide():
    return (_Builder(red=(-7, 0)).slide("red", (-4, 0), turn=math.pi / 2 * 0.9).slide("red", (-1.5, 0))
            .demo("turn_then_slide"))


@scenario("side_to_corner", "The red block starts straight out from the green block's east side, 2 blocks away, "
                            "and slides to its northeast, off its corner.")
def _side_to_corner():
    return _Builder(red=(2, 0)).slide("red", (1.6, 1.6)).demo("side_to_corner")


@scenario("corner_to_side", "The red block starts off the green block's southwest corner and slides round to "
                            "straight out from its west side.")
def _corner_to_side():
    return _Builder(red=(-1.8, -1.8)).slide("red", (-2.6, 0)).demo("corner_to_side")


@scenario("stack_on", "The red block is lifted and put on top of the green block.")
def _stack_on():
    b = _Builder(red=(4, 0))
    b.slide("red", (4, 0.001), heights=[1.6]).slide("red", (0, 0), heights=[1.6]).slide("red", (0, 0.001),
                                                                                         heights=[1.0])
    return b.demo("stack_on", heights=True)


@scenario("unstack", "The red block starts on top of the green block and is lifted off and put down 4 blocks "
                     "east.")
def _unstack():
    b = _Builder(red=(0, 0))
    b.z["red"] = 1.5 * B
    b.frames.clear()
    b._snap(6)
    b.slide("red", (0, 0.001), heights=[1.6]).slide("red", (4, 0), heights=[1.6]).slide("red", (4, 0.001),
                                                                                         heights=[0.0])
    return b.demo("unstack", heights=True)


@scenario("green_on_red", "The green block is lifted and put on top of the red block.")
def _green_on_red():
    b = _Builder(red=(4, 0))
    b.slide("green", (0, 0.001), heights=[1.6]).slide("green", (4, 0), heights=[1.6])
    b.slide("green", (4, 0.001), heights=[1.0])
    return b.demo("green_on_red", heights=True)


@scenario("stack_short", "The red block, right next to the green block, is lifted and put on top of it.")
def _stack_short():
    b = _Builder(red=(1.1, 0))
    b.slide("red", (1.1, 0.001), heights=[1.2]).slide("red", (0, 0), heights=[1.2]).slide("red", (0, 0.001),
                                                                                         heights=[1.0])
    return b.demo("stack_short", heights=True)


@scenario("hop_beside", "The red block is lifted and put down again 4 blocks east, 3 blocks south of the green "
                       "block (never on it or under it).")
def _hop_beside():
    b = _Builder(red=(-2, -3))
    b.slide("red", (-2, -2.999), heights=[1.2]).slide("red", (2, -3), heights=[1.2]).slide("red", (2, -2.999),
                                                                                            heights=[0.0])
    return b.demo("hop_beside", heights=True)


@scenario("carry_stack", "The red block rests on top of the green block; it is lifted a little and set back, and "
                         "the two slide 14 blocks east together.")
def _carry_stack():
    b = _Builder(red=(-7, 0), green=(-7, 0))
    b.z["red"] = 1.5 * B
    b.frames.clear()
    b._snap(6)
    b.slide("red", (-7, 0.001), heights=[1.7]).wait(0.3).slide("red", (-7, 0), heights=[1.0])
    n = 170
    for k in range(1, n + 1):
        u = k / n
        s = u * u * (3 - 2 * u)
        for who in ("red", "green"):
            b.pos[who] = np.array([(-7 + 14 * s) * B, 0.0])
        b._snap()
    return b.demo("carry_stack", heights=True)


@scenario("away_far", "The red block slides from 4 blocks east of the green block to 9 blocks east of it.")
def _away_far():
    return _Builder(red=(4, 0)).slide("red", (9, 0)).demo("away_far")


@scenario("in_and_out_short", "The red block comes a little closer to the green block, from 4 to 2 blocks east "
                              "of it, and goes back out to 4 blocks.")
def _in_and_out_short():
    return _Builder(red=(4, 0)).slide("red", (2, 0)).wait(0.4).slide("red", (4, 0.5)).demo("in_and_out_short")


@scenario("out_and_in_short", "The red block goes a little farther from the green block, from 2 to 4 blocks east "
                              "of it, and comes back in to 2 blocks.")
def _out_and_in_short():
    return _Builder(red=(2, 0)).slide("red", (4, 0)).wait(0.4).slide("red", (2, 0.5)).demo("out_and_in_short")


@scenario("round_and_back", "The red block goes half way round the green block counterclockwise, then back the "
                            "same way, clockwise.")
def _round_and_back():
    return _Builder().circle("red", "green", 0.5).circle("red", "green", -0.5, radius=3.0).demo("round_and_back")


@scenario("green_wiggle", "The red block stays put; the green block goes a little way round it one way, then "
                          "back, then the first way again, then back.")
def _green_wiggle():
    b = _Builder(red=(0, -2))
    for turns, radius in ((-0.125, 2.4), (0.125, 2.0), (-0.125, 2.4), (0.125, 2.0)):
        b.circle("green", "red", turns, radius=radius)
    return b.demo("green_wiggle")


@scenario("corner_short", "The red block slides 1.5 blocks east, then 1.5 blocks north.")
def _corner_short():
    return _Builder(red=(2, -3)).slide("red", (3.5, -3)).slide("red", (3.5, -1.5)).demo("corner_short")


def _p(template: str, feature: str, op: str, value: str | None = None, roles: tuple[str, ...] | None = None
       ) -> Pattern:
    from agent.core.features import FEATURES

    if roles is None:
        roles = ("theme",) if FEATURES[feature].arity == 1 else TL
    return Pattern(template, feature, roles, op, value)


# Each question form: its representative pattern, the scenario where the answer is yes and the one
# where it is no (chosen from what the words say; the test checks that the feature agrees).
_V = [  # value forms, (feature, op, value, roles): (always yes, no), (initial yes, no), (final yes, no)
    (("mos", "=", "m", None), ("round_ccw", "green_comes"), ("round_ccw", "green_then_red"),
     ("round_ccw", "red_then_green")),
    (("mos", "=", "s", ("landmark",)), ("round_ccw", "green_comes"), ("red_then_green", "green_then_red"),
     ("green_then_red", "red_then_green")),
    (("cardir", "=", "e", None), ("toward", "past"), ("toward", "past"), ("past", "north")),
    (("cardir", "!=", "e", None), ("past", "toward"), ("past", "toward"), ("north", "past")),
    (("qdc", "=", "close", None), ("round_ccw", "away"), ("away", "toward"), ("toward", "away")),
    (("qdc", "<=", "close", None), ("round_ccw", "past"), ("away", "toward"), ("toward", "away")),
    (("qdc", ">=", "far", None), ("away_far", "round_ccw"), ("toward", "away"), ("away", "toward")),
    (("qdc", "!=", "close", None), ("away_far", "round_ccw"), ("toward", "away"), ("away", "toward")),
    (("qtc_c1", "=", "-", None), ("toward", "away"), ("in_and_out", "away"), ("toward", "in_and_out")),
    (("qtc_c1", "!=", "-", None), ("away", "toward"), ("away", "in_and_out"), ("in_and_out", "toward")),
    (("qtc_c2", "=", "-", None), ("green_comes", "green_leaves"), ("green_comes", "green_leaves"),
     ("green_comes", "green_leaves")),
    (("qtc_c2", "!=", "-", None), ("green_leaves", "green_comes"), ("green_leaves", "green_comes"),
     ("green_leaves", "green_comes")),
    (("qtc_c3", "=", "-", None), ("round_cw", "round_ccw"), ("round_cw", "round_ccw"), ("round_cw", "round_ccw")),
    (("qtc_c3", "!=", "-", None), ("round_ccw", "round_cw"), ("round_ccw", "round_cw"), ("round_ccw", "round_cw")),
    (("qtc_c4", "=", "-", None), ("green_round", "green_comes"), ("green_round", "green_comes"),
     ("green_round", "green_comes")),
    (("qtc_c4", "!=", "-", None), ("green_comes", "green_round"), ("green_comes", "green_round"),
     ("green_comes", "green_round")),
    (("move_dir", "=", "n", None), ("north", "past"), ("north", "corner"), ("corner", "past")),
    (("move_dir", "!=", "n", None), ("past", "north"), ("corner", "north"), ("past", "corner")),
    (("turn", "=", "+", None), ("turn_ccw", "turn_cw"), ("turn_then_slide", "turn_cw"),
     ("turn_ccw", "turn_then_slide")),
    (("turn", "!=", "0", None), ("turn_cw", "toward"), ("turn_then_slide", "toward"),
     ("turn_ccw", "turn_then_slide")),
    (("align", "=", "face", None), ("toward", "round_ccw"), ("side_to_corner", "corner_to_side"),
     ("corner_to_side", "side_to_corner")),
    (("on", "=", "on", None), ("carry_stack", "stack_on"), ("unstack", "stack_on"), ("stack_on", "unstack")),
    (("on", "!=", "off", None), ("carry_stack", "hop_beside"), ("unstack", "stack_on"),
     ("green_on_red", "unstack")),
]

_R = {  # relation forms, (feature, op): (step yes, no) or None (never asked), (start_end yes, no)
    ("mos", "="): (("round_ccw", "stop_go"), ("round_ccw", "red_then_green")),
    ("mos", "!="): (None, ("red_then_green", "round_ccw")),
    ("qdc", "="): (("round_ccw", "away"), ("round_ccw", "toward")),
    ("qdc", "!="): (None, ("toward", "round_ccw")),
    ("qdc", ">="): (("toward", "in_and_out_short"), ("round_ccw", "away")),
    ("qdc", "<="): (("away", "out_and_in_short"), ("round_ccw", "toward")),
    ("qdc", ">"): (None, ("toward", "round_ccw")),
    ("qdc", "<"): (None, ("away", "round_ccw")),
    ("cardir", "="): (("toward", "round_ccw"), ("round_ccw", "past")),
    ("cardir", "!="): (None, ("past", "toward")),
    ("qtc_c1", "="): (("toward", "in_and_out_short"), ("toward", "in_and_out")),
    ("qtc_c1", "!="): (None, ("in_and_out", "toward")),
    ("qtc_c2", "="): (("green_comes", "stop_go"), ("green_comes", "red_then_green")),
    ("qtc_c2", "!="): (None, ("red_then_green", "green_comes")),
    ("qtc_c3", "="): (("round_ccw", "past"), ("round_cw", "round_and_back")),
    ("qtc_c3", "!="): (None, ("round_and_back", "round_cw")),
    ("qtc_c4", "="): (("green_round", "green_wiggle"), ("green_round", "green_then_red")),
    ("qtc_c4", "!="): (None, ("green_then_red", "green_round")),
    ("move_dir", "="): (("north", "corner_short"), ("north", "corner")),
    ("move_dir", "!="): (None, ("corner", "north")),
    ("turn", "="): (("turn_ccw", "turn_then_slide"), ("turn_ccw", "turn_then_slide")),
    ("turn", "!="): (None, ("turn_then_slide", "turn_ccw")),
    ("align", "="): (("toward", "side_to_corner"), ("toward", "side_to_corner")),
    ("align", "!="): (None, ("side_to_corner", "toward")),
    ("on", "="): (("hop_beside", "stack_short"), ("hop_beside", "stack_on")),
    ("on", "!="): (None, ("stack_on", "hop_beside")),
}


@dataclass(frozen=True, slots=True)
class Form:
    """One question form and its two examples (None: the form is never asked, see `never`)."""

    pattern: Pattern
    yes: str | None
    no: str | None
    never: str | None = None
    """Why the form is never asked, or None."""


NEVER_STEP = ("nothing changes at every step: a qualitative value must last two key frames (the noise handling "
              "drops shorter ones), so at most half the steps can change and the pattern never reaches the "
              "question threshold")


def forms() -> list[Form]:
    """Every question form with its examples, in the order of the templates and features."""
    out: list[Form] = []
    for (feature, op, value, roles), always, initial, final in _V:
        for template, pair in (("always", always), ("initial", initial), ("final", final)):
            out.append(Form(_p(template, feature, op, value, roles), *pair))
    for (feature, op), (step, start_end) in _R.items():
        out.append(Form(_p("step", feature, op), *(step or (None, None)), never=None if step else NEVER_STEP))
        out.append(Form(_p("start_end", feature, op), *start_end))
    return out


def demo(name: str) -> Demonstration:
    """The example demonstration `name` (SCENARIOS)."""
    return SCENARIOS[name].make()


def truth(p: Pattern, d: Demonstration) -> float:
    """The fraction of the demonstration on which p holds, as the learner judges it (NaN: unobserved)."""
    from agent.core.patterns import demo_series, holds

    series = demo_series(d, TL)
    s = series.series.get((p.feature, tuple(p.roles)))
    if s is None:
        return float("nan")
    return holds(p, s)[0]


def is_yes(p: Pattern, fraction: float) -> bool:
    """A clear yes: a durative pattern on every frame but noise (90%), a punctual one exactly."""
    from agent.core.learner import RECOGNITION_FRACTION

    if not np.isfinite(fraction):
        return False
    return fraction >= (RECOGNITION_FRACTION if p.template in ("always", "step") else 1.0)


def names() -> Mapping[str, str]:
    from nlg.questions import names_for

    return names_for({"theme": "red", "landmark": "green"})
