"""Feature types: the contract every FEATURES entry meets, QSRLib's values, hand-checked cases, properties."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

import qsrlib_reference as ref
from agent.core import features as F
from agent.core.features import FEATURES, UNDEFINED, FeatureError, Track, UnknownName

# ---------------------------------------------------------------------------------------
# Shared trajectories (positions in block sizes unless block_size says otherwise)


def _random_walk(seed: int, n_frames: int, n_objects: int, scale: float) -> Track:
    rng = np.random.default_rng(seed)
    steps = rng.normal(scale=scale, size=(n_frames, n_objects, 2))
    still = rng.random((n_frames, n_objects)) < 0.3  # exact zero moves: mos s, QTC 0
    steps[still] = 0.0
    pos = rng.uniform(-4, 4, size=(1, n_objects, 2)) + np.cumsum(steps, axis=0)
    yaw = np.cumsum(rng.normal(scale=0.4, size=(n_frames, n_objects)), axis=0)
    return Track(pos, yaw)


def _grid_ties() -> Track:
    """Exact distances on bounds (1.2, 3, 6), moves of exactly 0.05 and 0.02, axes and diagonals."""
    a = [(0, 0), (1.2, 0), (0, 3), (6, 0), (1.8, 2.4), (0, 0), (0.05, 0), (0.05, 0.02), (0.03, 0.06), (0.03, 0.06)]
    b = [(0, 0), (0, 0), (0, 0), (0, 0), (0, 0), (3, 3), (3, 3), (3, 3.02), (3, 3.02), (3.03, 3.02)]
    c = [(1, 1)] * 4 + [(1, -1), (-1, -1), (-1, 1), (-1.05, 1), (-1.05, 1.0), (-1.05, 1.02)]
    return Track(np.stack([np.array(a, float), np.array(b, float), np.array(c, float)], axis=1))


def _cardir_boundaries() -> Track:
    """Differences on which QSRLib's angle is exactly a multiple of 45 degrees (sector boundaries)."""
    def angle(dx: float, dy: float) -> float:
        a = (math.atan2(dx, dy) * (180 / math.pi)) + 22.5
        return 360.0 + a if a < 0.0 else a

    ties = []
    for k in range(8):
        theta = math.radians(-22.5 + 45 * k)
        for scale in (1.0, 0.37):
            dy = scale if math.cos(theta) > 0 else -scale
            dx = math.tan(theta) * dy
            up = down = dx
            for _ in range(200):  # walk ulp by ulp both ways from the rounded boundary
                hit = [x for x in (up, down) if (angle(x, dy) / 45.0).is_integer()]
                if hit:
                    ties.append((hit[0], dy))
                    break
                up, down = float(np.nextafter(up, math.inf)), float(np.nextafter(down, -math.inf))
    assert len(ties) >= 12  # the search itself must find ties, else this test proves nothing
    # frame t: object 0 at -(dx, dy), object 1 at the origin, so QSRLib's dx = x1 - x0 is exact
    pos = np.array([[(-dx, -dy), (0.0, 0.0)] for dx, dy in ties])
    return Track(pos)


def _stacked() -> Track:
    """Blocks lifted onto each other and off again: heights on and near the `on` bounds."""
    rng = np.random.default_rng(5)
    n_frames, n = 40, 4
    pos = rng.choice([0.0, 0.3, 0.49, 0.5, 0.51, 1.0], size=(n_frames, n, 2)) * rng.choice([-1, 1], size=(n_frames, n, 2))
    z = 0.5 + rng.choice([0.0, 0.5, 0.99, 1.0, 1.5, 1.51, 2.0, 3.0], size=(n_frames, n))
    return Track(pos, None, z)


TRAJECTORIES = {
    "random_small_steps": (_random_walk(0, 60, 4, 0.04), 1.0),
    "random_big_steps": (_random_walk(1, 40, 3, 1.5), 1.0),
    "random_metres": (_random_walk(2, 50, 3, 0.002), 0.05),
    "grid_ties": (_grid_ties(), 1.0),
    "cardir_boundaries": (_cardir_boundaries(), 1.0),
    "stacked": (_stacked(), 1.0),
}


# ---------------------------------------------------------------------------------------
# Naive per-frame versions: QSRLib's transcribed functions, one frame and pair at a time


def _naive_turn(track: Track, params) -> list:
    n_frames, n = track.pos.shape[:2]
    if track.yaw is None:
        return [[None] * n for _ in range(n_frames)]
    period = 2 * math.pi / params["symmetry"]
    out = [[None] * n]
    for t in range(1, n_frames):
        row = []
        for o in range(n):
            delta = float(track.yaw[t, o]) - float(track.yaw[t - 1, o])
            delta = (delta + period / 2) % period - period / 2
            row.append("-" if delta < -params["threshold"] else "+" if delta > params["threshold"] else "0")
        out.append(row)
    return out


def _naive_align(track: Track, params) -> list:
    n_frames, n = track.pos.shape[:2]
    period = 2 * math.pi / params["symmetry"]
    out = []
    for t in range(n_frames):
        rows = []
        for i in range(n):
            row = []
            for j in range(n):
                dx, dy = (float(v) for v in track.pos[t, i] - track.pos[t, j])
                if i == j:
                    row.append(None)
                    continue
                yaw = 0.0 if track.yaw is None else float(track.yaw[t, j])
                off = (math.atan2(dy, dx) - yaw) % period
                row.append("face" if min(off, period - off) <= math.radians(params["face_deg"]) else "corner")
            rows.append(row)
        out.append(rows)
    return out


def _naive_qdc(track: Track, params) -> list:
    bounds = list(params["bounds"])
    # QSRLib's argd wants a value for every label; the last label's is never used.
    values = bounds + [bounds[-1] + 1.0]
    return ref.argd_frames(track.pos, dict(zip(F.QDC.alphabet, values)))


def _naive_qtc(index: int):
    def naive(track: Track, params) -> list:
        frames = ref.qtc_c_frames(track.pos, params["q"])
        return [[[None if s is None else s.split(",")[index] for s in row] for row in rows] for rows in frames]
    return naive


def _naive_cardir(track: Track, params) -> list:
    # QSRLib returns None when rounding turns a tiny negative angle into exactly 360 (sector 8);
    # we give the sector it borders, 's' (documented in docs/features.md).
    frames = ref.cardir_frames(track.pos)
    return [[[("s" if s is None and i != j else s) for j, s in enumerate(row)] for i, row in enumerate(rows)]
            for rows in frames]


def _naive_on(track: Track, params) -> list:
    n_frames, n = track.pos.shape[:2]
    out = []
    for t in range(n_frames):
        rows = []
        for i in range(n):
            row = []
            for j in range(n):
                if i == j:
                    row.append(None)
                    continue
                dx, dy = (float(v) for v in track.pos[t, i] - track.pos[t, j])
                dz = 0.0 if track.z is None else float(track.z[t, i] - track.z[t, j])
                over = abs(dx) < params["reach"] and abs(dy) < params["reach"]
                if over and abs(dz - params["height"]) <= params["height_tol"]:
                    row.append("on")
                elif over and abs(dz + params["height"]) <= params["height_tol"]:
                    row.append("under")
                else:
                    row.append("off")
            rows.append(row)
        out.append(rows)
    return out


NAIVE = {
    "mos": lambda track, p: ref.mos_frames(track.pos, p["q"]),
    "cardir": _naive_cardir,
    "qdc": _naive_qdc,
    "qtc_c1": _naive_qtc(0),
    "qtc_c2": _naive_qtc(1),
    "qtc_c3": _naive_qtc(2),
    "qtc_c4": _naive_qtc(3),
    "move_dir": lambda track, p: [[("s" if s is None and t else s) for s in row]  # as for cardir
                                  for t, row in enumerate(ref.move_dir_frames(track.pos, p["q"]))],
    "turn": _naive_turn,
    "align": _naive_align,
    "on": _naive_on,
}


def _labels(feature, codes: np.ndarray) -> list:
    return np.vectorize(lambda c: None if c == UNDEFINED else feature.alphabet[c], otypes=[object])(codes).tolist()


# ---------------------------------------------------------------------------------------
# The contract: every entry


@pytest.mark.parametrize("feature", list(FEATURES), ids=FEATURES.names())
@pytest.mark.parametrize("trajectory", list(TRAJECTORIES))
def test_features_contract(feature, trajectory):
    track, block_size = TRAJECTORIES[trajectory]
    codes = F.compute(feature.name, track, block_size=block_size)
    n_frames, n = track.pos.shape[:2]
    assert codes.dtype == np.int8
    assert codes.shape == ((n_frames, n) if feature.arity == 1 else (n_frames, n, n))
    assert np.all((codes == UNDEFINED) | ((codes >= 0) & (codes < len(feature.alphabet))))
    assert len(feature.bias) == len(feature.alphabet)
    if feature.undefined_first:
        assert np.all(codes[0] == UNDEFINED)
    if feature.arity == 2:
        assert np.all(codes[:, np.arange(n), np.arange(n)] == UNDEFINED)
        off = ~np.eye(n, dtype=bool)
        assert np.all(codes[int(feature.undefined_first):, off] != UNDEFINED)
    # vectorised == the naive per-frame loop over QSRLib's own functions
    params = F.resolve_params(feature, None, block_size)
    assert _labels(feature, codes) == NAIVE[feature.name](track, params)


def test_features_every_entry_has_a_naive_version():
    assert set(NAIVE) == set(FEATURES.names())


def test_features_contract_checks_can_fail():
    track, _ = TRAJECTORIES["random_small_steps"]
    codes = F.compute("cardir", track)
    codes[5, 0, 1] = (codes[5, 0, 1] + 1) % 8
    assert _labels(F.CARDIR, codes) != NAIVE["cardir"](track, {})


def test_features_cardir_boundaries_hit_every_sector_edge():
    track, _ = TRAJECTORIES["cardir_boundaries"]
    got = set(_labels(F.CARDIR, F.compute("cardir", track))[t][0][1] for t in range(track.n_frames))
    assert got == set(F.CARDIR.alphabet[:8])


@pytest.mark.parametrize("q", [0.01, 0.05, 0.3])
def test_features_qtc_and_mos_match_qsrlib_for_other_thresholds(q):
    track, _ = TRAJECTORIES["grid_ties"]
    for name in ("mos", "qtc_c1", "qtc_c2", "qtc_c3", "qtc_c4", "move_dir"):
        feature = FEATURES[name]
        assert _labels(feature, F.compute(name, track, {"q": q})) == NAIVE[name](track, {"q": q}), name


def _ulp_sweep(value: float, half_width: int) -> list[float]:
    out, up, down = [value], value, value
    for _ in range(half_width):
        up, down = float(np.nextafter(up, math.inf)), float(np.nextafter(down, -math.inf))
        out += [up, down]
    return out


def test_features_mos_ties_decide_as_qsrlib():
    # q swept ulp by ulp across each distance: QSRLib's sqrt(dx**2 + dy**2) (libm pow) decides
    # moves found by search on which x ** 2 + y ** 2 and x * x + y * y round differently
    pow_differs = [(0.4846648782067015, -0.7014955301795535), (-0.2965202265185906, 0.8286036346607191),
                   (-1.076375113873722, 0.3179441370849919)]
    rng = np.random.default_rng(7)
    moves = np.concatenate([np.array(pow_differs), rng.normal(size=(20, 2))])
    pos = np.stack([np.zeros_like(moves), moves])  # 2 frames, one object per move
    track = Track(pos)
    for o in range(len(moves)):
        for q in _ulp_sweep(float(np.hypot(*pos[1, o])), 3):
            got = _labels(F.MOS, F.compute("mos", track, {"q": q}))
            assert got == ref.mos_frames(pos, q)


@pytest.mark.parametrize("seed", range(6))
def test_features_qtc_ties_decide_as_qsrlib(seed):
    # q swept ulp by ulp across each component's distance: QSRLib's np.linalg.det decides
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-2, 2, size=(2, 2, 2))
    track = Track(pos)
    (k0, l0), (k1, l1) = pos
    u = (l0 - k0) / np.linalg.norm(l0 - k0)
    cross = lambda a: abs(a[0] * u[1] - a[1] * u[0])
    for d in (abs(np.dot(k1 - k0, u)), abs(np.dot(l1 - l0, u)), cross(k1 - k0), cross(l1 - l0)):
        for q in _ulp_sweep(float(d), 24):
            codes = F.compute_all(track, {n: {"q": q} for n in ("qtc_c1", "qtc_c2", "qtc_c3", "qtc_c4")},
                                  names=["qtc_c1", "qtc_c2", "qtc_c3", "qtc_c4"])
            mine = [",".join(F.QTC_C1.alphabet[codes[f"qtc_c{c}"][1, i, j]] for c in range(1, 5))
                    for i, j in ((0, 1), (1, 0))]
            theirs = ref.qtc_c_frames(pos, q)[1]
            assert mine == [theirs[0][1], theirs[1][0]], q


@pytest.mark.parametrize("bounds", [(0.5, 1.2, 3.0), (1.2, 3.0, 6.0), (2.4, 3.6, 4.2)])
def test_features_qdc_matches_argd_with_bounds(bounds):
    track, _ = TRAJECTORIES["grid_ties"]
    got = _labels(F.QDC, F.compute("qdc", track, {"bounds": bounds}))
    assert got == _naive_qdc(track, {"bounds": bounds})


def test_features_compute_all_equals_compute():
    track, block_size = TRAJECTORIES["random_metres"]
    params = {"qdc": {"bounds": [1, 2, 3]}, "mos": {"q": 0.1}, "qtc_c2": {"q": 0.05}}
    everything = F.compute_all(track, params, block_size=block_size)
    assert set(everything) == set(FEATURES.names())
    for name, codes in everything.items():
        np.testing.assert_array_equal(codes, F.compute(name, track, params.get(name), block_size))


# ---------------------------------------------------------------------------------------
# Hand-checked cases


def _code_at(name, pos, params=None, yaw=None, frame=-1, pair=(0, 1)):
    feature = FEATURES[name]
    codes = F.compute(name, Track(np.asarray(pos, float), None if yaw is None else np.asarray(yaw, float)), params)
    c = codes[frame][pair] if feature.arity == 2 else codes[frame][pair[0]]
    return None if c == UNDEFINED else feature.alphabet[c]


@pytest.mark.parametrize(
    "a, b, expected",
    [((0, 1), (0, 0), "n"), ((1, 1), (0, 0), "ne"), ((1, 0), (0, 0), "e"), ((0, -2), (0, 0), "s"),
     ((-1, -1), (0, 0), "sw"), ((-3, 0), (0, 0), "w"), ((-1, 1), (0, 0), "nw"), ((2, 2), (2, 2), "eq"),
     ((0.3, 1), (0, 0), "n"), ((1, 0.3), (0, 0), "e")],
)
def test_features_cardir_hand_checked(a, b, expected):
    assert _code_at("cardir", [[a, b]]) == expected


@pytest.mark.parametrize("clockwise, expected", [(True, "-"), (False, "+")])
def test_features_qtc_c3_sign_of_motion_around(clockwise, expected):
    # k starts east of l and moves a quarter step around it; y up, so clockwise goes south
    step = (1, -0.3) if clockwise else (1, 0.3)  # along the tangent
    pos = [[(1, 0), (0, 0)], [step, (0, 0)]]
    assert _code_at("qtc_c3", pos) == expected
    assert _code_at("qtc_c1", pos) == "0"  # along the tangent: neither towards nor away


@pytest.mark.parametrize(
    "k1, expected",
    [((0.5, 0), "-"), ((1.5, 0), "+"), ((1.01, 0), "0")],
)
def test_features_qtc_c1_towards_and_away(k1, expected):
    assert _code_at("qtc_c1", [[(1, 0), (0, 0)], [k1, (0, 0)]]) == expected


def test_features_qtc_c2_c4_describe_l():
    # l moves towards k and to the left of the directed line l->k (l->k points east, left is north)
    pos = [[(1, 0), (0, 0)], [(1, 0), (0.2, 0.3)]]
    assert (_code_at("qtc_c1", pos), _code_at("qtc_c2", pos), _code_at("qtc_c3", pos), _code_at("qtc_c4", pos)) == (
        "0", "-", "0", "-")


@pytest.mark.parametrize("move, expected", [((0, 1), "n"), ((0.5, 0.5), "ne"), ((-1, 0), "w"), ((0.01, 0), "none")])
def test_features_move_dir_hand_checked(move, expected):
    assert _code_at("move_dir", [[(3, 3)], [(3 + move[0], 3 + move[1])]], pair=(0,)) == expected


@pytest.mark.parametrize(
    "delta, symmetry, expected",
    [(0.3, 4, "+"), (-0.3, 4, "-"), (0.01, 4, "0"), (math.pi / 2, 4, "0"), (math.pi / 2 + 0.2, 4, "+"),
     (math.pi / 2, 1, "+"), (-math.pi / 2 + 0.2, 4, "+"), (2 * math.pi - 0.2, 1, "-")],
)
def test_features_turn_hand_checked(delta, symmetry, expected):
    got = _code_at("turn", [[(0, 0)], [(0, 0)]], {"symmetry": symmetry}, yaw=[[1.0], [1.0 + delta]], pair=(0,))
    assert got == expected


def test_features_turn_undefined_without_yaw():
    codes = F.compute("turn", Track(np.zeros((5, 2, 2))))
    assert np.all(codes == UNDEFINED)


@pytest.mark.parametrize("move, q, expected", [((0.05, 0), 0.05, "s"), ((0.0501, 0), 0.05, "m"), ((0, 0), 0.01, "s")])
def test_features_mos_strictly_more_than_q(move, q, expected):
    assert _code_at("mos", [[(0, 0)], [move]], {"q": q}, pair=(0,)) == expected


@pytest.mark.parametrize("d, expected", [(1.2, "adjacent"), (1.2000001, "close"), (3, "close"), (6, "far"), (6.5, "very_far"), (0, "adjacent")])
def test_features_qdc_bound_belongs_to_its_label(d, expected):
    assert _code_at("qdc", [[(d, 0), (0, 0)]]) == expected


def test_features_length_params_scale_with_block_size():
    pos = [[(0, 0)], [(0.004, 0)]]  # 4 mm: mos q default 0.05 block = 2.5 mm at 5 cm blocks
    track = Track(np.array(pos, float))
    assert F.compute("mos", track, block_size=0.05)[1, 0] == F.MOS.code("m")
    assert F.compute("mos", track, block_size=0.1)[1, 0] == F.MOS.code("s")
    assert F.resolve_params(F.QDC, None, 0.05)["bounds"] == pytest.approx((0.06, 0.15, 0.3))


# ---------------------------------------------------------------------------------------
# Properties

_OPPOSITE = {"n": "s", "ne": "sw", "e": "w", "se": "nw", "s": "n", "sw": "ne", "w": "e", "nw": "se", "eq": "eq"}


@pytest.mark.parametrize("trajectory", ["random_small_steps", "random_big_steps"])
def test_features_swapping_a_pair_mirrors_cardir(trajectory):
    track, _ = TRAJECTORIES[trajectory]
    labels = np.array(_labels(F.CARDIR, F.compute("cardir", track)), dtype=object)
    n = track.n_objects
    for i in range(n):
        for j in range(n):
            if i != j:
                assert [_OPPOSITE[v] for v in labels[:, i, j]] == list(labels[:, j, i])


def test_features_swapping_a_pair_swaps_qtc_components_and_keeps_qdc():
    track, _ = TRAJECTORIES["random_big_steps"]
    c = F.compute_all(track, names=["qdc", "qtc_c1", "qtc_c2", "qtc_c3", "qtc_c4"])
    np.testing.assert_array_equal(c["qdc"], np.swapaxes(c["qdc"], 1, 2))
    np.testing.assert_array_equal(c["qtc_c1"], np.swapaxes(c["qtc_c2"], 1, 2))
    np.testing.assert_array_equal(c["qtc_c3"], np.swapaxes(c["qtc_c4"], 1, 2))


def test_features_move_dir_none_exactly_when_mos_static():
    track, _ = TRAJECTORIES["random_small_steps"]
    mos, move = F.compute("mos", track), F.compute("move_dir", track)
    np.testing.assert_array_equal(mos[1:] == F.MOS.code("s"), move[1:] == F.MOVE_DIR.code("none"))


def test_features_bias_defaults():
    assert F.QDC.bias == (1.0, 0.5, pytest.approx(1 / 3), 0.25)
    assert F.MOS.bias == (1.0, 1.0)
    for feature in FEATURES:
        if not feature.ordered and feature.name not in ("mos", "align", "on"):
            assert feature.bias == pytest.approx((1 / len(feature.alphabet),) * len(feature.alphabet))
    assert F.ALIGN.bias == (1.0, 0.5)  # face to face is salient, as qdc's adjacent (documented)
    assert F.ON.bias == (1.0, 1.0, 0.5)  # one block on another is salient, as adjacent (documented)
    assert [f.name for f in FEATURES if f.ordered] == ["qdc"]


# ---------------------------------------------------------------------------------------
# Registry and parameter errors


def test_features_unknown_name_lists_known_ones():
    with pytest.raises(UnknownName) as err:
        FEATURES["cardri"]
    assert str(err.value).startswith("no feature type 'cardri'; known: align, cardir, mos, move_dir, on, qdc, qtc_c1")
    assert isinstance(err.value, KeyError)
    assert "cardir" in FEATURES and "cardri" not in FEATURES
    assert FEATURES.names() == ("mos", "cardir", "qdc", "qtc_c1", "qtc_c2", "qtc_c3", "qtc_c4", "move_dir", "turn",
                                "align", "on")


def test_features_registry_rejects_duplicate_names():
    with pytest.raises(ValueError, match="duplicate feature type 'mos'"):
        F.Registry("feature type", (F.MOS, F.CARDIR, F.MOS))


@pytest.mark.parametrize(
    "name, params, message",
    [
        ("mos", {"q": -1}, "The 'q' parameter of mos must be > 0. Got -1."),
        ("mos", {"q": 0}, "The 'q' parameter of mos must be > 0. Got 0."),
        ("qtc_c3", {"q": "big"}, "The 'q' parameter of qtc_c3 must be a number. Got 'big'."),
        ("mos", {"quantisation_factor": 0.1}, "unknown parameter 'quantisation_factor' of mos; known: q"),
        ("cardir", {"q": 1}, "unknown parameter 'q' of cardir; known: none"),
        ("qdc", {"bounds": [1, 2]}, "The 'bounds' parameter of qdc must be a sequence of 3 numbers"),
        ("qdc", {"bounds": [1, 3, 2]}, "strictly increasing"),
        ("qdc", {"bounds": "1,2,3"}, "a sequence of 3 upper bounds"),
        ("turn", {"symmetry": 0}, "The 'symmetry' parameter of turn must be an integer >= 1. Got 0."),
        ("turn", {"threshold": float("nan")}, "The 'threshold' parameter of turn must be > 0."),
    ],
)
def test_features_bad_params_fail(name, params, message):
    with pytest.raises(FeatureError) as err:
        F.compute(name, Track(np.zeros((2, 2, 2))), params)
    assert message in str(err.value)


def test_features_compute_all_rejects_unknown_feature_names():
    track = Track(np.zeros((2, 2, 2)))
    with pytest.raises(UnknownName, match="no feature type 'qtc'"):
        F.compute_all(track, {"qtc": {"q": 0.1}})
    with pytest.raises(UnknownName, match="no feature type 'dist'"):
        F.compute_all(track, names=["dist"])


def test_features_code_names_the_alphabet():
    assert F.CARDIR.code("n") == 0 and F.QDC.code("very_far") == 3
    with pytest.raises(FeatureError, match="'north' is not a value of cardir; its values are n ne e se s sw w nw eq"):
        F.CARDIR.code("north")


@pytest.mark.parametrize(
    "pos, yaw, message",
    [(np.zeros((3, 2)), None, "pos must have shape"), (np.full((2, 1, 2), np.nan), None, "finite"),
     (np.zeros((2, 2, 2)), np.zeros((2, 3)), "yaw must have shape (2, 2)")],
)
def test_features_track_checks_shapes(pos, yaw, message):
    with pytest.raises(FeatureError) as err:
        Track(pos, yaw)
    assert message in str(err.value)


def test_features_track_is_read_only():
    pos = np.zeros((2, 1, 2))
    track = Track(pos)
    pos[0, 0, 0] = 5.0
    assert track.pos[0, 0, 0] == 0.0
    with pytest.raises(ValueError):
        track.pos[0, 0, 0] = 1.0


def test_features_core_imports_no_adapter_library():
    code = ("import sys, agent.core.features; "
            "print(sorted({'zenoh', 'pybullet', 'vosk', 'spacy'} & set(sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("theta_deg, yaw_deg, expected", [
    (0, 0, "face"), (14, 0, "face"), (16, 0, "corner"), (45, 0, "corner"), (90, 0, "face"),
    (45, 45, "face"), (30, 20, "face"), (-100, 0, "face"), (60, 0, "corner"),
])
def test_features_align_hand_checked(theta_deg, yaw_deg, expected):
    a = (math.cos(math.radians(theta_deg)), math.sin(math.radians(theta_deg)))
    track = Track(np.array([[a, (0.0, 0.0)]]), np.array([[0.0, math.radians(yaw_deg)]]))
    assert F.FEATURES["align"].alphabet[F.compute("align", track)[0, 0, 1]] == expected


@pytest.mark.parametrize("dx, dz, expected", [
    (0.0, 1.0, "on"), (0.45, 1.0, "on"), (0.55, 1.0, "off"), (0.0, 1.5, "on"), (0.0, 1.6, "off"),
    (0.0, 0.4, "off"), (0.0, -1.0, "under"), (0.2, -1.2, "under"), (0.0, 0.0, "off"), (1.0, 0.0, "off"),
])
def test_features_on_hand_checked(dx, dz, expected):
    track = Track(np.array([[(dx, 0.1), (0.0, 0.1)]]), None, np.array([[0.5 + dz, 0.5]]))
    assert F.ON.alphabet[F.compute("on", track)[0, 0, 1]] == expected


def test_features_on_without_heights_is_off_and_scales_with_block_size():
    track = Track(np.array([[(0.0, 0.0), (0.0, 0.0)]]))
    assert F.compute("on", track)[0, 0, 1] == F.ON.code("off")
    metres = Track(np.array([[(0.01, 0.0), (0.0, 0.0)]]), None, np.array([[0.075, 0.025]]))
    assert F.compute("on", metres, block_size=0.05)[0, 0, 1] == F.ON.code("on")
    assert F.compute("on", metres, block_size=0.05)[0, 1, 0] == F.ON.code("under")
