"""QSRLib's request/response API (agent/qsrlib.py) against the QSRLib transcription (tests/qsrlib_reference.py)."""

from __future__ import annotations

import numpy as np
import pytest

import qsrlib_reference as ref
from agent.qsrlib import (
    Object_State,
    QSRlib,
    QSRlib_Request_Message,
    QSRlibError,
    World_Trace,
    qtc_collapse,
    qtc_validate,
)

NAMES = ("o1", "o2", "o3")
RELATIONS = {"touch": 0.05, "near": 0.2, "far": 1.0}


def _world(pos, z=None, names=NAMES):
    return World_Trace.from_arrays(list(range(len(pos))), names[:pos.shape[1]], pos, z)


def _ask(which, world, dynamic_args=None):
    return QSRlib().request_qsrs(req_msg=QSRlib_Request_Message(which_qsr=which, input_data=world,
                                                                dynamic_args=dynamic_args or {})).qsrs


@pytest.fixture
def pos():
    rng = np.random.default_rng(3)
    p = np.cumsum(rng.normal(scale=0.05, size=(12, 3, 2)), axis=0)
    p[4:7, 2] = p[3, 2]  # o3 stands still: mos s, QTC zeros
    return p


def test_qsrlib_values_are_qsrlibs(pos):
    args = {"argd": {"qsr_relations_and_values": RELATIONS}, "qtcs": {"no_collapse": True, "validate": False},
            "mos": {"quantisation_factor": 0.01}}
    got = _ask(["argd", "cardir", "mos", "qtccs", "qtcbs"], _world(pos), args)
    cardir, argd = ref.cardir_frames(pos), ref.argd_frames(pos, RELATIONS)
    mos, qtc = ref.mos_frames(pos, 0.01), ref.qtc_c_frames(pos, 0.0)  # QSRLib's default quantisation: 0
    assert got.get_sorted_timestamps() == list(range(12))
    for t in range(12):
        state = got.trace[t].qsrs
        for i, a in enumerate(NAMES):
            if t:
                assert state[a].qsr == {"mos": mos[t][i]}
            for j, b in enumerate(NAMES):
                if i != j:
                    want = {"argd": argd[t][i][j], "cardir": cardir[t][i][j]}
                    if t:
                        want.update(qtccs=qtc[t][i][j], qtcbs=",".join(qtc[t][i][j].split(",")[:2]))
                    assert state[f"{a},{b}"].qsr == want, (t, a, b)


def test_qsrlib_argd_in_3d_where_heights_are_given(pos):
    z = np.full(pos.shape[:2], 0.025)
    z[:, 1] = 0.5  # o2 high above the table
    got = _ask("argd", _world(pos, z), {"argd": {"qsr_relations_and_values": RELATIONS}})
    want = ref.argd_frames(pos, RELATIONS, z)
    assert all(got.trace[t].qsrs["o1,o2"].qsr["argd"] == want[t][0][1] for t in range(len(pos)))
    assert any(want[t][0][1] != ref.argd_frames(pos, RELATIONS)[t][0][1] for t in range(len(pos)))


@pytest.mark.parametrize("qtc_type, width", [("c", 4), ("b", 2)])
def test_qsrlib_qtc_defaults_collapse_and_validate_as_qsrlib(pos, qtc_type, width):
    name = "qtccs" if qtc_type == "c" else "qtcbs"
    got = _ask(name, _world(pos[:, :2]), {"qtcs": {"quantisation_factor": 0.02}})  # validate, collapse: defaults
    codes = np.array([[[{"-": -1, "0": 0, "+": 1}[c] for c in s.split(",")] for s in row]
                      for row in (r[0][1:] for r in ref.qtc_c_frames(pos[:, :2], 0.02)[1:])])[:, 0, :width]
    want = ref.validate_qtc_sequence(ref.collapse_similar_states(codes.astype(float), qtc_type), qtc_type)
    states = [got.trace[t].qsrs["o1,o2"].qsr[name] for t in got.get_sorted_timestamps()]
    assert got.get_sorted_timestamps() == list(range(1, len(want) + 1))  # QSRLib numbers the states 1, 2, ...
    assert states == [",".join("-0+"[int(v) + 1] for v in row) for row in want]


@pytest.mark.parametrize("seed", range(20))
def test_qsrlib_validate_and_collapse_are_the_transcriptions(seed):
    rng = np.random.default_rng(seed)
    states = rng.integers(-1, 2, size=(rng.integers(1, 12), 4))
    np.testing.assert_array_equal(qtc_collapse(states), ref.collapse_similar_states(states))
    np.testing.assert_array_equal(qtc_validate(states), ref.validate_qtc_sequence(states.astype(float)))


def test_qsrlib_qsrs_for_and_missing_objects(pos):
    world = _world(pos)
    del world.trace[5].objects["o3"]  # o3 not seen at timestamp 5
    got = _ask(["cardir", "mos"], world, {"for_all_qsrs": {"qsrs_for": [("o1", "o3"), "o2"]}})
    assert set(got.trace[4].qsrs) == {"o1,o3", "o2"}  # pairs for cardir, names for mos
    assert set(got.trace[5].qsrs) == {"o2"}
    got = _ask("mos", world, {"mos": {"qsrs_for": ["o3"]}})
    assert 5 not in got.trace and 6 not in got.trace and set(got.trace[7].qsrs) == {"o3"}


@pytest.mark.parametrize("which, args, message", [
    ("rcc8", {}, "not served here"),
    ("argd", {}, r"qsr_relations_and_values'\] not set"),
    ("mos", {"mos": {"quantisation_factor": -1}}, ">= 0"),
    ("qtccs", {"qtccs": {"validate": "yes"}}, "boolean"),
    ("qtccs", {"qtccs": {"colour": 1}}, "unknown parameter"),
])
def test_qsrlib_refuses_what_qsrlib_refuses(pos, which, args, message):
    with pytest.raises(QSRlibError, match=message):
        _ask(which, _world(pos), args)


def test_qsrlib_object_states_as_qsrlib_scripts_add_them():
    world = World_Trace()
    world.add_object_state_series([Object_State(name="o1", timestamp=t, x=float(t), y=1.0, xsize=5, ysize=8)
                                   for t in range(3)])
    world.add_object_state_series([Object_State(name="o2", timestamp=t, x=0.0, y=0.0) for t in range(3)])
    got = _ask("cardir", world)
    assert [got.trace[t].qsrs["o1,o2"].qsr["cardir"] for t in range(3)] == ["n", "ne", "ne"]


def test_qsrlib_docs_example_prints_what_it_says(capsys):
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "qsrlib.md").read_text(encoding="utf-8")
    code = text.split("```python\n", 1)[1].split("```", 1)[0]
    exec(compile(code, "docs/qsrlib.md", "exec"), {})
    said = capsys.readouterr().out.splitlines()
    comment = code.split("# 1 o1,o2 ", 1)[1].splitlines()[0]
    assert f"1 o1,o2 {comment}" in said and len(said) == 6
