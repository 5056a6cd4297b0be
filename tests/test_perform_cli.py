"""`showme perform`: learned concept + scene file -> executed trajectory, pictures, result JSON."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agent.cli import UsageError, main
from agent.commands.learn import learn
from agent.commands.perform import parse_bind, perform_files
from agent.core import synthetic
from agent.core.concepts import DYNAMIC_ROLES, Pattern
from agent.trajectory_io import read_trajectory_csv
from sim.scene import Block, Scene, Table, random_scene

SHOWME = str(Path(sys.executable).parent / "showme")
TL = ("theme", "landmark")
ROW = {Pattern("step", "qdc", DYNAMIC_ROLES, "="), Pattern("step", "cardir", DYNAMIC_ROLES, "=")}
AROUND = {Pattern("always", "mos", ("landmark",), "=", "s"), Pattern("always", "mos", ("theme",), "=", "m"),
          Pattern("step", "qdc", TL, "="), Pattern("step", "qtc_c3", TL, "=")}


def _learn_file(tmp_path: Path, demo, confirm, name: str, **kw) -> Path:
    """A concept file as `showme learn --out` writes it, taught by a teacher that says yes
    to `confirm`, no to the rest, and stop once everything in `confirm` is confirmed."""
    demo_path = tmp_path / f"{name}_demo.json"
    demo_path.write_text(json.dumps(demo.to_json()))
    said_yes: set = set()

    def teacher(ms, text, parts):
        if confirm <= said_yes:
            return "stop"
        said_yes.update(m.pattern for m in ms if m.pattern in confirm)
        wrong = {k for k, m in enumerate(ms) if m.pattern not in confirm}
        if len(ms) == 1:
            return not wrong
        return wrong or True

    out = tmp_path / f"{name}.json"
    assert learn([str(demo_path)], None, None, teacher=teacher, out_path=str(out), name=name,
                 out=io.StringIO(), **kw) == 0
    return out


def _scene_file(tmp_path: Path, scene: Scene, name: str = "scene.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(scene.to_json()))
    return path


def _two_blocks(theme_xy=(0.0, -0.12)) -> Scene:
    return Scene(table=Table(size=(1.2, 0.9)), block_size=0.05,
                 objects=(Block("red", "red", 0.05, theme_xy), Block("green", "green", 0.05, (0.0, 0.0))))


@pytest.fixture
def row_concept(tmp_path):
    return _learn_file(tmp_path, synthetic.row(), ROW, "row", dynamic=True)


def test_perform_cli_performs_a_learned_row_and_writes_the_trajectory_and_pictures(tmp_path, row_concept):
    doc = json.loads(row_concept.read_text())
    assert {(p["template"], p["feature"]) for p in doc["confirmed"]} == {("step", "qdc"), ("step", "cardir")}
    scene = random_scene(np.random.default_rng(5), 4)
    out = io.StringIO()
    traj, png, gif = tmp_path / "row.csv", tmp_path / "row.png", tmp_path / "row.gif"
    code = perform_files(str(row_concept), str(_scene_file(tmp_path, scene)), {}, str(traj), str(png), str(gif),
                         seed=0, stdout=out)
    result = json.loads(out.getvalue())
    assert code == 0, result
    assert result["ok"] and result["failed"] == [] and result["score"] == 1.0
    assert sorted(result["order"]) == sorted(scene.ids)
    assert result["n_steps"] >= 4 and result["planning_s"] >= 0
    frames, objects, pos = read_trajectory_csv(traj)
    assert set(objects) == set(scene.ids) and pos.shape == (len(frames), 4, 2)
    assert result["trajectory"]["n_frames"] == len(frames)
    # the blocks end evenly spaced along one line, in the order they were moved
    end = pos[-1][[objects.index(o) for o in result["order"]]] / scene.block_size
    gaps = np.linalg.norm(np.diff(end, axis=0), axis=1)
    assert gaps.max() - gaps.min() < 0.25
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and gif.read_bytes()[:6] in (b"GIF89a", b"GIF87a")


def test_perform_cli_performs_around_with_a_binding(tmp_path):
    concept = _learn_file(tmp_path, synthetic.around(wobble=0.25), AROUND, "around")
    out = io.StringIO()
    traj, png = tmp_path / "around.csv", tmp_path / "around.png"
    code = perform_files(str(concept), str(_scene_file(tmp_path, _two_blocks())), parse_bind("theme=red,landmark=green"),
                         str(traj), str(png), stdout=out)
    result = json.loads(out.getvalue())
    assert code == 0, result
    frames, objects, pos = read_trajectory_csv(traj)
    rel = pos[:, objects.index("red")] - pos[:, objects.index("green")]
    sweep = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
    assert abs(sweep[-1] - sweep[0]) >= 1.1 * np.pi
    assert png.stat().st_size > 10_000


@pytest.mark.parametrize("text, expected", [
    ("theme=red,landmark=green", {"theme": "red", "landmark": "green"}),
    (" theme = red ", {"theme": "red"}),
    ("", {}),
])
def test_perform_cli_parse_bind(text, expected):
    assert parse_bind(text) == expected


@pytest.mark.parametrize("text, message", [("theme", "not ROLE=ID"), ("theme=red,theme=blue", "bound twice"),
                                           ("=red", "not ROLE=ID")])
def test_perform_cli_parse_bind_rejects_malformed_bindings(text, message):
    with pytest.raises(UsageError, match=message):
        parse_bind(text)


def test_perform_cli_rejects_bad_files_and_unknown_ids(tmp_path, row_concept):
    scene = _scene_file(tmp_path, random_scene(np.random.default_rng(1), 3))
    traj = str(tmp_path / "t.csv")
    bad_json = tmp_path / "bad.json"
    bad_json.write_text("{not json")
    cases = [
        ((str(tmp_path / "missing.json"), str(scene), {}), "no such file"),
        ((str(bad_json), str(scene), {}), "bad.json:1: not JSON"),
        ((str(row_concept), str(bad_json), {}), "bad.json:1: not JSON"),
        ((str(row_concept), str(tmp_path / "nowhere.json"), {}), "cannot read"),
        ((str(row_concept), str(scene), {"theme": "red"}), "has no role 'theme'"),
    ]
    for args, message in cases:
        with pytest.raises(UsageError, match=message):
            perform_files(*args, traj, stdout=io.StringIO())
    around = _learn_file(tmp_path, synthetic.around(wobble=0.25), AROUND, "around")
    two = _scene_file(tmp_path, _two_blocks(), "two.json")
    with pytest.raises(UsageError, match="has no object 'purple'"):
        perform_files(str(around), str(two), {"theme": "purple", "landmark": "green"}, traj, stdout=io.StringIO())
    with pytest.raises(UsageError, match="role 'landmark'"):
        perform_files(str(around), str(two), {"theme": "red"}, traj, stdout=io.StringIO())
    assert not Path(traj).exists()


def test_perform_cli_rejects_impossible_scenes(tmp_path, row_concept):
    overlapping = tmp_path / "overlap.json"
    overlapping.write_text(json.dumps({"schema": 1, "objects": [
        {"id": "red", "colour": "red", "position": [0.0, 0.0]},
        {"id": "green", "colour": "green", "position": [0.02, 0.0]}]}))
    with pytest.raises(UsageError, match="overlap"):
        perform_files(str(row_concept), str(overlapping), {}, str(tmp_path / "t.csv"), stdout=io.StringIO())
    lonely = _scene_file(tmp_path, Scene(table=Table(size=(1.2, 0.9)), block_size=0.05,
                                         objects=(Block("red", "red", 0.05, (0.0, 0.0)),)), "one.json")
    out = io.StringIO()
    with pytest.raises(UsageError, match="at least 2 blocks"):
        perform_files(str(row_concept), str(lonely), {}, str(tmp_path / "t.csv"), stdout=out)
    assert json.loads(out.getvalue())["ok"] is False  # the result is still printed


def test_perform_cli_main_exits_2_with_one_stderr_line(tmp_path, row_concept, capsys):
    code = main(["perform", "--concept", str(row_concept), "--scene", str(tmp_path / "none.json"),
                 "--out", str(tmp_path / "t.csv")])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("showme perform: ") and "cannot read" in err[0]


def test_perform_cli_installed_script_performs_a_row(tmp_path, row_concept):
    scene = _scene_file(tmp_path, random_scene(np.random.default_rng(8), 4))
    traj = tmp_path / "row.csv"
    proc = subprocess.run([SHOWME, "perform", "--concept", str(row_concept), "--scene", str(scene),
                           "--out", str(traj), "--seed", "3"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert result["ok"] and traj.exists()
    frames, objects, pos = read_trajectory_csv(traj)
    assert len(frames) == result["trajectory"]["n_frames"]


def test_perform_cli_out_has_the_setup_moves_and_marks_where_the_action_starts(tmp_path):
    # toward, asked when the red block already touches the green one: it first puts the red
    # block where it could begin, then slides it toward the green block
    toward = {Pattern("always", "mos", ("landmark",), "=", "s"), Pattern("always", "mos", ("theme",), "=", "m"),
              Pattern("step", "qtc_c1", TL, "="), Pattern("start_end", "qdc", TL, ">")}
    concept = _learn_file(tmp_path, synthetic.straight(start=(0.35, 0.0), end=(0.07, 0.0)), toward, "toward")
    scene = _scene_file(tmp_path, _two_blocks((0.0, -0.052)), "touching.json")
    out, traj = io.StringIO(), tmp_path / "toward.csv"
    code = perform_files(str(concept), str(scene), parse_bind("theme=red,landmark=green"), str(traj), stdout=out)
    result = json.loads(out.getvalue())
    assert code == 0, result
    assert result["message"] == "First I put the red block where it could begin."
    assert result["setup_steps"] and all(s["obj"] == "red" for s in result["setup_steps"])
    start = result["trajectory"]["action_start_frame"]
    frames, objects, pos = read_trajectory_csv(traj)
    assert 0 < start < len(frames) == result["trajectory"]["n_frames"]
    red, green = objects.index("red"), objects.index("green")
    d = np.linalg.norm(pos[:, red] - pos[:, green], axis=1) / 0.05
    # the setup takes the red block away to where the action begins; from there it goes nearer
    assert d[0] < 1.2 and d[start] > 2 * d[0]
    setup_end = result["setup_steps"][-1]
    assert np.allclose(pos[start, red], (setup_end["x"], setup_end["y"]), atol=0.005)
    assert d[-1] < d[start] - 1.0 and np.all(np.diff(d[start:]) <= 0.005)


def test_perform_cli_out_keeps_each_blocks_turn(tmp_path):
    """In a scene of turned blocks the trajectory file has each block's yaw (it had x, y and z
    only, so `showme render` drew the performance squared up and a lesson from it had no turns)."""
    from agent.trajectory_io import read_trajectory_csv_all

    toward = {Pattern("always", "mos", ("landmark",), "=", "s"), Pattern("always", "mos", ("theme",), "=", "m"),
              Pattern("step", "qtc_c1", TL, "="), Pattern("start_end", "qdc", TL, ">")}
    concept = _learn_file(tmp_path, synthetic.straight(start=(0.35, 0.0), end=(0.07, 0.0)), toward, "toward")
    scene = Scene(table=Table(size=(1.2, 0.9)), block_size=0.05,
                  objects=(Block("red", "red", 0.05, (-0.3, -0.1), yaw=0.6), Block("green", "green", 0.05, (0.1, 0.05), yaw=0.3)))
    traj = tmp_path / "turned.csv"
    assert perform_files(str(concept), str(_scene_file(tmp_path, scene)), parse_bind("theme=red,landmark=green"),
                         str(traj), stdout=io.StringIO()) == 0
    _, objects, _, _, yaw = read_trajectory_csv_all(traj)
    assert yaw is not None
    assert yaw[0, objects.index("green")] == pytest.approx(0.3, abs=1e-3)
    assert yaw[0, objects.index("red")] == pytest.approx(0.6, abs=1e-3)

