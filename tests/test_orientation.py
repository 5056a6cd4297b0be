"""What a demonstration does not show is not asked (issue 9): a demonstration whose poses carry no
orientation (a client's frames without yaw, a trajectory CSV without a yaw column, a real-demos
file without its rotation columns) gives no question about how blocks turn or line up, and no such
pattern in the concept; the same demonstration with its orientations still gives them."""

from __future__ import annotations

import csv
import dataclasses
import io
import re

import numpy as np
import pytest

from agent import realdata
from agent.bus.keys import Keys
from agent.bus.messages import DialogueTurn, to_json
from agent.client import Client
from agent.teacher import TruthfulTeacher
from sim.capture import demo_message, frames_to_demonstration
from sim.tracker import csv_frames, real_demo_frames

ORIENTATION_FEATURES = {"align", "turn"}
"""The feature types about how blocks are turned (features.FeatureType.needs_yaw)."""

SHOWN = "SlidePast:Session1:2"
"""A real recording whose lesson asks about lining up and turning when its orientations are given."""


def _asked(turn: DialogueTurn) -> set[str]:
    """The feature types a question turn asks about (every part of a grouped one)."""
    q = turn.question
    return {q.feature, *(p.feature for p in q.patterns)}


def _features(concept: dict) -> set[str]:
    return {p["feature"] for key in ("confirmed", "preferred", "rejected") for p in concept.get(key) or ()}


def _lesson_over_zenoh(client_session, data: dict) -> tuple[list[set[str]], dict]:
    """The lesson of `data` (a demo message's data object) held by a client on its own zenoh session,
    answered truthfully; the features each question asked, and the concept learned."""
    demos = realdata.load()
    shown = realdata.select(demos, SHOWN)[0]
    teacher = TruthfulTeacher.from_demos([d.demo for d in demos if d.action == shown.action and d is not shown],
                                         ("theme", "landmark"))
    asked = []
    with Client(client_session, Keys(), timeout_s=120) as client, client.conversation() as chat:
        reply = chat.say("Can you move the red block past the green block?")
        assert reply.expects.value == "demonstration", reply.text
        reply = chat.show(data)
        while reply[-1].act.value == "ask_confirm" and reply.question is not None and len(asked) < 40:
            asked.append(_asked(reply[-1]))
            reply = chat.say(teacher.reply(reply.question))
        assert reply[-1].act.value != "ask_confirm", "the lesson did not end"
        names = [c.name for c in client.concepts()]
        assert names == ["past"], names
        concept = client.concept(names[0])
    return asked, concept


def _strip_orientation(data: dict) -> dict:
    """The demo data object as a client that tracks positions only sends it: no yaw, no orientation."""
    frames = [{**f, "objects": [{k: v for k, v in o.items() if k not in ("yaw", "orientation")} for o in f["objects"]]}
              for f in data["frames"]]
    return {**data, "frames": frames}


def _real_frames() -> dict:
    frames, binding = real_demo_frames(realdata.default_path(), SHOWN, {"theme": "red", "landmark": "green"})
    from agent.bus.messages import DemoMessage

    return to_json(DemoMessage(frames=tuple(frames), binding=binding))


@pytest.mark.slow
def test_frames_without_yaw_from_a_client_ask_nothing_about_orientation(zenoh_pair, parser, chat_scene, tmp_path):
    """An agent on one zenoh session (tcp loopback, scouting off), a client on another sending the
    recording's pose frames: with yaw as the tracker gives it, and as a positions-only client
    sends it (no yaw, no orientation field). Each lesson has an empty store of its own."""
    from agent.node import AgentNode
    from agent.store import ConceptStore

    server, client_session = zenoh_pair

    def lesson(data, k):
        with ConceptStore(tmp_path / f"concepts-{k}.db") as store, \
                AgentNode(server, Keys(), store=store, parse=parser.parse, scene_factory=lambda: chat_scene,
                          instance=f"test{k}"):
            return _lesson_over_zenoh(client_session, data)

    with_yaw = _real_frames()
    assert all("yaw" in o for f in with_yaw["frames"] for o in f["objects"])
    asked, concept = lesson(with_yaw, 0)
    assert any(a & ORIENTATION_FEATURES for a in asked), asked  # shown: asked about, as before
    assert _features(concept) & ORIENTATION_FEATURES

    without = _strip_orientation(with_yaw)
    assert not any("yaw" in o or "orientation" in o for f in without["frames"] for o in f["objects"])
    asked, concept = lesson(without, 1)
    assert asked and not any(a & ORIENTATION_FEATURES for a in asked), asked
    assert _features(concept) and not _features(concept) & ORIENTATION_FEATURES, _features(concept)


def _yawless_real_csv(tmp_path):
    """A copy of the development set without its rotation columns (a tracker that sees no orientation)."""
    src = realdata.default_path()
    out = tmp_path / "no_rotations.csv"
    with open(src, newline="") as f, open(out, "w", newline="") as g:
        rows = csv.DictReader(f)
        keep = [c for c in rows.fieldnames if c not in realdata.ROT_COLUMNS]
        w = csv.DictWriter(g, keep, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    return out


def test_real_demos_without_rotation_columns_show_no_orientations(tmp_path):
    path = _yawless_real_csv(tmp_path)
    assert realdata.is_real_format(path)
    plain = realdata.select(realdata.load(path), SHOWN)[0].demo
    turned = realdata.select(realdata.load(), SHOWN)[0].demo
    assert plain.yaw is None and turned.yaw is not None and np.allclose(plain.pos, turned.pos)
    # replayed by the tracker and captured, as `showme lesson` does: still without orientations
    frames, binding = real_demo_frames(path, SHOWN, {"theme": "red", "landmark": "green"})
    assert all(o.yaw is None for f in frames for o in f.objects)
    assert frames_to_demonstration(frames, binding).yaw is None
    assert frames_to_demonstration(*real_demo_frames(realdata.default_path(), SHOWN,
                                                     {"theme": "red", "landmark": "green"})).yaw is not None
    half = tmp_path / "half.csv"
    half.write_text(path.read_text().replace("landmark_y", "landmark_y,mover_rot", 1))
    with pytest.raises(Exception, match="mover_rot without landmark_rot"):
        realdata.load(half)


def test_tracker_replay_of_a_trajectory_csv_keeps_its_yaw_or_its_lack(tmp_path):
    rows = [(i, o, x, y) for i in range(10) for o, x, y in (("red", -0.2, 0.02 * i), ("green", 0.1, 0.0))]
    plain, turned = tmp_path / "plain.csv", tmp_path / "turned.csv"
    plain.write_text("frame,object,x,y\n" + "".join(f"{i},{o},{x},{y}\n" for i, o, x, y in rows))
    turned.write_text("frame,object,x,y,yaw\n" + "".join(f"{i},{o},{x},{y},{0.01 * i}\n" for i, o, x, y in rows))
    binding = {"theme": "red", "landmark": "green"}
    assert frames_to_demonstration(csv_frames(plain), binding).yaw is None
    demo = frames_to_demonstration(csv_frames(turned), binding)
    assert demo.yaw is not None and np.allclose(demo.yaw[:, 0], 0.01 * np.arange(10))
    bad = tmp_path / "bad.csv"
    bad.write_text("frame,object,x,y,yaw\n0,red,0,0,north\n")
    with pytest.raises(Exception, match="bad.csv:2: .*yaw"):
        csv_frames(bad)


def test_a_yaw_column_in_degrees_is_a_clear_error_and_radians_over_several_turns_are_not(tmp_path):
    """yaw is radians (docs): a file written in degrees (a block at 90, or turning 3 degrees a
    frame) says so instead of turning the block 14 full turns; a block unwrapped over three
    full turns in radians, turning a little each frame, and a tracker flipping a square's
    reading by a quarter turn within one turn, read as they are."""
    from agent.cli import main

    def write(name, yaws):
        path = tmp_path / name
        path.write_text("frame,object,x,y,yaw\n" + "".join(
            f"{i},red,{0.02 * i},0,{y}\n{i},green,0.3,0.1,0\n" for i, y in enumerate(yaws)))
        return path

    for name, yaws in (("still.csv", [90.0] * 30), ("turning.csv", [3.0 * i for i in range(30)])):
        with pytest.raises(Exception, match=f"{name}: the yaw column looks like degrees.*radians"):
            csv_frames(write(name, yaws))
        assert main(["learn", str(tmp_path / name), "--theme", "red", "--landmark", "green"]) == 2
    spun = write("spun.csv", [0.7 * i for i in range(30)])  # 20 radians: three turns, 40 degrees a frame
    assert frames_to_demonstration(csv_frames(spun), {"theme": "red", "landmark": "green"}).yaw[-1, 0] == pytest.approx(20.3)
    flips = write("flips.csv", [(i % 2) * np.pi / 2 for i in range(30)])
    assert frames_to_demonstration(csv_frames(flips), {"theme": "red", "landmark": "green"}).yaw is not None
    # a client's pose frames in degrees (the demo message of docs/api.md) get the same answer
    frames = csv_frames(flips)
    in_degrees = [dataclasses.replace(f, objects=tuple(dataclasses.replace(o, yaw=90.0) for o in f.objects))
                  for f in frames]
    with pytest.raises(Exception, match="yaw readings look like degrees.*radians"):
        frames_to_demonstration(in_degrees, {"theme": "red", "landmark": "green"})


@pytest.mark.slow
def test_lesson_from_a_recording_without_rotations_asks_nothing_about_orientation(tmp_path):
    """`showme lesson --demo SlidePast:Session1:2 --seed 7 --text` (agent.commands.lesson.lesson):
    with the recording's rotation columns it asks about lining up; from the same recording without
    them it does not, and the concept has no orientation pattern."""
    import json

    from agent.commands.lesson import lesson

    def run(data, folder):
        out = io.StringIO()
        lesson(SHOWN, str(data) if data else None, str(folder), seed=7, out=out, voice=False)
        said = [line for line in out.getvalue().splitlines() if line.startswith("Robot:")]
        concept = json.loads((folder / "concept.json").read_text())
        return said, concept

    said, concept = run(_yawless_real_csv(tmp_path), tmp_path / "plain")
    assert any("Is that right?" in s or s.endswith("?") for s in said[1:])  # it did ask
    assert not any(re.search(r"off a corner|\bturn", s) for s in said), "\n".join(said)
    assert not _features(concept) & ORIENTATION_FEATURES
    said, concept = run(None, tmp_path / "turned")
    assert any(re.search(r"off a corner|\bturn", s) for s in said), "\n".join(said)
