"""`showme qsr` and the trajectory CSV reader: in-process, plus the installed script once."""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agent.cli import UsageError
from agent.commands.qsr import qsr
from agent.core import features as F
from agent.trajectory_io import (
    TrajectoryError,
    read_trajectory_csv,
    read_trajectory_csv_fast,
    read_trajectory_csv_z,
    write_trajectory_csv,
)
from qsrlib_reference import argd_frames, mos_frames, qtc_c_frames

SHOWME = Path(sys.executable).with_name("showme")
"""The installed console script of this checkout's environment (a clone at any path works)."""

# red starts 0.1 m east of green and moves a quarter turn counter-clockwise around it
AROUND = """frame,object,x,y,z
0,red,0.1,0,0.025
0,green,0,0,0.025
1,red,0,0.1,0.025
1,green,0,0,0.025
2,red,-0.1,0,0.025
2,green,0,0,0.025
"""


def _write(tmp_path: Path, text: str, name: str = "traj.csv") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _run(path, **kwargs) -> list[dict]:
    out = io.StringIO()
    assert qsr(str(path), out=out, **kwargs) == 0
    return [json.loads(line) for line in out.getvalue().splitlines()]


def test_qsr_cli_read_write_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    pos = rng.normal(size=(5, 3, 2))
    path = tmp_path / "t.csv"
    write_trajectory_csv(path, [10, 11, 12, 13, 14], ("a", "b", "c"), pos)
    frames, objects, back = read_trajectory_csv(path)
    assert frames.tolist() == [10, 11, 12, 13, 14]
    assert objects == ("a", "b", "c")
    np.testing.assert_array_equal(back, pos)


def test_qsr_cli_reader_sorts_frames_and_keeps_object_order(tmp_path):
    path = _write(tmp_path, "object,frame,y,x\nb,2,1,0\na,2,0,0\nb,1,5,6\na,1,3,4\n")
    frames, objects, pos = read_trajectory_csv(path)
    assert frames.tolist() == [1, 2] and objects == ("b", "a")
    assert pos[0].tolist() == [[6, 5], [4, 3]]


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "traj.csv:1: empty file"),
        ("frame,object,x\n0,a,1\n", "traj.csv:1: missing column y"),
        ("frame,object,x,y,colour\n0,a,1,2,red\n", "traj.csv:1: unknown column colour"),
        ("frame,object,x,y\n", "traj.csv:2: no data rows"),
        ("frame,object,x,y\n0,a,1,2\n0,b,one,2\n", "traj.csv:3: x is not a number: 'one'"),
        ("frame,object,x,y\n0,a,1,nan\n", "traj.csv:2: y must be finite"),
        ("frame,object,x,y\n0.5,a,1,2\n", "traj.csv:2: frame is not an integer: '0.5'"),
        ("frame,object,x,y\n0,a,1\n", "traj.csv:2: 3 fields, expected 4"),
        ("frame,object,x,y\n0,a,1,2\n0,a,1,2\n", "traj.csv:3: object 'a' appears twice in frame 0"),
        ("frame,object,x,y\n0,a,1,2\n0,b,1,2\n1,a,1,2\n2,a,1,2\n2,b,0,0\n", "traj.csv:4: object 'b' missing in frame 1"),
    ],
)
def test_qsr_cli_bad_csv_names_file_and_line(tmp_path, text, message):
    path = _write(tmp_path, text)
    with pytest.raises(TrajectoryError) as err:
        read_trajectory_csv(path)
    assert str(err.value).startswith(str(path.parent / message.split(":")[0]) + ":" + message.split(":", 1)[1])
    with pytest.raises(UsageError, match="traj.csv:"):
        qsr(str(path), out=io.StringIO())


def test_qsr_cli_prints_one_line_per_frame_and_pair(tmp_path):
    lines = _run(_write(tmp_path, AROUND))
    assert [(r["frame"], r["a"], r["b"]) for r in lines] == [
        (f, a, b) for f in (0, 1, 2) for a, b in (("red", "green"), ("green", "red"))]
    first = lines[0]
    assert first == {"frame": 0, "a": "red", "b": "green", "cardir": "e", "qdc": "close",
                     "qtc_c": None, "mos_a": None, "mos_b": None}
    second = lines[2]  # red north of green, it moved, green did not; counter-clockwise: C3 +
    assert (second["cardir"], second["mos_a"], second["mos_b"]) == ("n", "m", "s")
    assert second["qtc_c"].split(",")[2] == "+"
    assert lines[3]["cardir"] == "s"


def test_qsr_cli_values_equal_the_core(tmp_path):
    rng = np.random.default_rng(4)
    pos = np.cumsum(rng.normal(scale=0.02, size=(6, 3, 2)), axis=0)
    path = tmp_path / "r.csv"
    write_trajectory_csv(path, range(6), ("a", "b", "c"), pos)
    lines = _run(path, block_size=0.04)
    track = F.Track(pos)
    codes = F.compute_all(track, block_size=0.04)
    idx = {"a": 0, "b": 1, "c": 2}
    for r in lines:
        t, i, j = r["frame"], idx[r["a"]], idx[r["b"]]
        assert r["cardir"] == F.CARDIR.alphabet[codes["cardir"][t, i, j]]
        assert r["qdc"] == F.QDC.alphabet[codes["qdc"][t, i, j]]
        if t:
            assert r["qtc_c"] == ",".join("-0+"[codes[f"qtc_c{c}"][t, i, j]] for c in range(1, 5))
            assert r["mos_b"] == F.MOS.alphabet[codes["mos"][t, j]]


def test_qsr_cli_options_in_csv_units(tmp_path):
    path = _write(tmp_path, AROUND)
    # QSRLib argd: sorted by bound; past the last used bound comes the last label
    lines = _run(path, qdc="far=1,touch=0.05,near=0.1", pairs="red:green", mos_q=0.2, qtc_q=0.5)
    assert len(lines) == 3
    assert [r["qdc"] for r in lines] == ["near", "near", "near"]
    assert lines[1]["mos_a"] == "s" and lines[1]["qtc_c"] == "0,0,0,0"
    assert _run(path, qdc="touch=0.05,far=0.07", pairs="green:red")[0]["qdc"] == "far"


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"pairs": "red:blue"}, "--pairs: no object 'blue'"),
        ({"pairs": "red"}, "--pairs: expected A:B"),
        ({"pairs": "red:red"}, "pairs an object with itself"),
        ({"qdc": "near"}, "--qdc: expected LABEL=BOUND"),
        ({"qdc": "near=x"}, "--qdc: bound of 'near' is not a number"),
        ({"qdc": "near=1,near=2"}, "given twice"),
        ({"qdc": "a=1,b=1,c=2"}, "strictly increasing"),
        ({"mos_q": -1.0}, "--mos-q must be >= 0"),
        ({"block_size": 0.0}, "--block-size must be > 0"),
    ],
)
def test_qsr_cli_bad_options(tmp_path, kwargs, message):
    with pytest.raises(UsageError, match=message):
        qsr(str(_write(tmp_path, AROUND)), out=io.StringIO(), **kwargs)


def test_qsr_cli_installed_script(tmp_path):
    good = _write(tmp_path, AROUND)
    done = subprocess.run([str(SHOWME), "qsr", str(good), "--pairs", "green:red"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    rows = [json.loads(line) for line in done.stdout.splitlines()]
    assert [r["cardir"] for r in rows] == ["w", "s", "e"]
    bad = _write(tmp_path, "frame,object,x,y\n0,a,1,2\n0,b,x,2\n", "bad.csv")
    done = subprocess.run([str(SHOWME), "qsr", str(bad)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.strip() == f"showme qsr: {bad}:3: x is not a number: 'x'"


def test_qsr_cli_quantisation_zero_as_qsrlib_allows(tmp_path):
    rng = np.random.default_rng(7)
    pos = np.cumsum(rng.normal(scale=0.01, size=(8, 3, 2)), axis=0)
    pos[3:5, 1] = pos[2, 1]  # b stands still for two frames: exactly no motion
    path = tmp_path / "q0.csv"
    write_trajectory_csv(path, range(8), ("a", "b", "c"), pos)
    lines = _run(path, mos_q=0.0, qtc_q=0.0)
    idx = {"a": 0, "b": 1, "c": 2}
    mos = mos_frames(pos, 0.0)
    qtc = qtc_c_frames(pos, 0.0)
    for r in lines:
        t, i, j = r["frame"], idx[r["a"]], idx[r["b"]]
        if t:
            assert r["mos_a"] == mos[t][i] and r["mos_b"] == mos[t][j]
            assert r["qtc_c"] == qtc[t][i][j]
    assert {r["mos_a"] for r in lines if r["a"] == "b" and r["frame"] in (3, 4)} == {"s"}


def test_qsr_cli_qdc_in_3d_when_the_csv_has_z(tmp_path):
    # green is straight above red's place: 0.1 m apart in 3-D, 0 on the table plane
    path = _write(tmp_path, "frame,object,x,y,z\n0,red,0,0,0.025\n0,green,0,0,0.125\n")
    (first, _) = _run(path, qdc="touch=0.06,near=0.2,far=1")
    assert first["qdc"] == "near"
    frames, objects, pos, z = read_trajectory_csv_z(path)
    assert argd_frames(pos, {"touch": 0.06, "near": 0.2, "far": 1}, z)[0][0][1] == "near"
    assert argd_frames(pos, {"touch": 0.06, "near": 0.2, "far": 1})[0][0][1] == "touch"  # 2-D: on top


def test_qsr_cli_csv_format_has_the_same_values(tmp_path):
    rng = np.random.default_rng(5)
    pos = np.cumsum(rng.normal(scale=0.02, size=(6, 3, 2)), axis=0)
    path = tmp_path / "r.csv"
    write_trajectory_csv(path, range(6), ("a", "b", "c"), pos)
    rows = list(csv.DictReader(io.StringIO(_text(path, fmt="csv"))))
    lines = _run(path)
    assert len(rows) == len(lines)
    for row, line in zip(rows, lines):
        qtc = ",".join(row[f"qtc_c{k}"] for k in range(1, 5)) if row["qtc_c1"] else None
        assert (int(row["frame"]), row["a"], row["b"], row["cardir"], row["qdc"], qtc, row["mos_a"] or None,
                row["mos_b"] or None) == tuple(line.values())


def _text(path, **kwargs) -> str:
    out = io.StringIO()
    assert qsr(str(path), out=out, **kwargs) == 0
    return out.getvalue()


def test_qsr_cli_lines_are_json_dumps_of_the_records(tmp_path):
    rng = np.random.default_rng(9)
    pos = np.cumsum(rng.normal(scale=0.03, size=(40, 4, 2)), axis=0)
    path = tmp_path / "r.csv"
    write_trajectory_csv(path, range(100, 140), ("red", "green", "o\"q", "d,e"), pos)
    for line in _text(path).splitlines():
        assert line == json.dumps(json.loads(line))  # what json.dumps of the record writes, byte for byte


@pytest.mark.parametrize("text", [
    "frame,object,x,y\n0,a,1,2\n0,b,3,4\n1,b,5,6\n1,a,7,8\n",
    "object,y,frame,x,z\nb,1,2,0,0.5\na,0,2,0,0.5\nb,5,1,6,0.5\na,3,1,4,0.5\n",
    "frame,object,x,y\n0, a,1,2\n0,b,3,4\n",  # a padded id: the careful reader strips it
    "frame,object,x,y\n0,a,1,2\n\n0,b,3,4\n",
    "frame,object,x,y\n0,a,1,2\n0,a,3,4\n",
    "frame,object,x,y\n0,a,nan,2\n",
    "frame,object,x,y\n0,a,1,2\n1,b,3,4\n",
    "frame,object,x,y,colour\n0,a,1,2,red\n",
])
def test_qsr_cli_fast_reader_reads_what_the_careful_one_reads(tmp_path, text):
    path = _write(tmp_path, text)
    fast = read_trajectory_csv_fast(path)
    try:
        careful = read_trajectory_csv_z(path)
    except TrajectoryError:
        assert fast is None
        return
    if fast is not None:
        assert fast[0].tolist() == careful[0].tolist() and fast[1] == careful[1]
        np.testing.assert_array_equal(fast[2], careful[2])
        assert (fast[3] is None) == (careful[3] is None)
        if fast[3] is not None:
            np.testing.assert_array_equal(fast[3], careful[3])
