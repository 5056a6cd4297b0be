"""The tracker peer (sim/tracker.py): recordings, noise, and publishing on scene/poses."""

from __future__ import annotations

import numpy as np
import pytest

from agent import realdata
from agent.bus import messages as m
from agent.bus.keys import Keys
from agent.bus.node import Inbox, wait_until
from sim.capture import frames_to_demonstration
from sim.peer import SimPeer
from sim.tracker import (
    ReplaySource,
    SimSource,
    Tracker,
    TrackerError,
    add_noise,
    csv_frames,
    load_recording,
    parse_ids,
)
from sim.world import World

REAL = realdata.default_path()


def test_tracker_real_demo_is_centred_renamed_and_in_metres():
    frames, binding = load_recording(REAL, select="SlideAround:Session1:0", ids={"theme": "red"})
    assert binding == {"theme": "red", "landmark": "landmark"}
    assert len(frames) == 165 and frames[1].t == pytest.approx(1 / 30)
    xy = np.array([[o.position[:2] for o in f.objects] for f in frames])
    assert np.allclose((xy.reshape(-1, 2).min(0) + xy.reshape(-1, 2).max(0)) / 2, 0.0, atol=1e-9)
    raw = [d for d in realdata.load(REAL) if d.selector == "SlideAround:Session1:0"][0].demo
    assert np.allclose(np.diff(xy[:, 0], axis=0), np.diff(raw.pos[:, 0], axis=0))  # metres, not rescaled
    assert frames[0].objects[0].size == 0.15
    demo = frames_to_demonstration(frames, binding)
    assert demo.objects == ("red", "landmark")


@pytest.mark.parametrize("select,match", [("SlideAround", "matches 8"), ("Jump", "no demonstration")])
def test_tracker_real_demo_selection_must_name_one(select, match):
    with pytest.raises(TrackerError, match=match):
        load_recording(REAL, select=select)


def test_tracker_csv_recording(tmp_path):
    path = tmp_path / "rec.csv"
    path.write_text("frame,object,x,y\n10,red,0.0,0.0\n10,green,0.1,0.0\n11,red,0.01,0.0\n11,green,0.1,0.0\n")
    frames = csv_frames(path)
    assert [f.t for f in frames] == [0.0, pytest.approx(1 / 30)]
    assert frames[1].objects[0].position == (0.01, 0.0, 0.025) and frames[0].objects[1].colour == "green"


@pytest.mark.parametrize("text,match", [("frame,obj,x,y\n", "missing column"), ("frame,object,x,y\n1,red,a,0\n", ":2:"),
                                        ("frame,object,x,y\n1,Red Block,0,0\n", ":2:.*object")])
def test_tracker_bad_csv_names_the_line(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(TrackerError, match=match):
        csv_frames(path)


def test_tracker_noise_is_seeded_and_has_the_given_sigma():
    frame = m.ScenePoses(t=0.0, objects=(m.ObjectPose(id="red", colour="red", size=0.05, position=(0.0, 0.0, 0.025)),))
    a = [add_noise(frame, np.random.default_rng(3), 0.01) for _ in range(2)]
    assert a[0] == a[1]
    rng = np.random.default_rng(1)
    xs = np.array([add_noise(frame, rng, 0.01).objects[0].position[:2] for _ in range(4000)])
    assert np.std(xs) == pytest.approx(0.01, rel=0.05) and abs(np.mean(xs)) < 1e-3
    assert add_noise(frame, rng, 0.0) == frame


def test_tracker_parse_ids():
    assert parse_ids("theme=red, landmark=green") == {"theme": "red", "landmark": "green"}
    with pytest.raises(TrackerError):
        parse_ids("theme:red")


def test_tracker_replays_a_recording_on_scene_poses(zenoh_pair):
    server, client = zenoh_pair
    keys = Keys()
    frames, binding = load_recording(REAL, select="SlideToward:Session1:0")
    with Inbox(client, keys.scene_poses()) as inbox, \
            Tracker(server, ReplaySource(frames), keys, speed=50.0, instance="t") as tracker:
        wait_until(lambda: tracker._publisher.matching_status.matching, what="a poses subscriber")
        assert tracker.run() == len(frames)
        wait_until(lambda: inbox.n_received == len(frames), what="every frame")
    got = [r.message(m.ScenePoses) for r in inbox.drain()]
    assert [e.data for e in got] == frames and {e.source for e in got} == {"tracker/t"}


def test_tracker_from_sim_republishes_noisy_ground_truth(zenoh_pair):
    import threading

    server, client = zenoh_pair
    sim_keys, keys = Keys("truth"), Keys()
    stop = threading.Event()
    with SimPeer(server, World(), sim_keys, instance="s", idle_poses_s=0.05), \
            Inbox(client, keys.scene_poses()) as inbox:
        source = SimSource(client, sim_keys, sigma_m=0.002, rng=np.random.default_rng(0), stop=stop)
        try:
            with Tracker(client, source, keys, instance="t") as tracker:
                assert tracker.run(stop, max_frames=5) == 5
        finally:
            source.close()
        wait_until(lambda: inbox.n_received >= 5, what="noisy frames")
    first = inbox.drain()[0].message(m.ScenePoses)
    red = [o for o in first.data.objects if o.id == "red"][0]
    assert first.source == "tracker/t"
    assert 0 < abs(red.position[0] - (-0.15)) < 0.02


def test_tracker_frames_of_a_demonstration_with_heights_come_back_through_capture():
    from agent.core import synthetic
    from sim.tracker import demonstration_frames

    demo = synthetic.stack(("red", "green", "blue"))
    frames = demonstration_frames(demo)
    assert max(o.position[2] for o in frames[-1].objects) > 2 * demo.block_size  # a tower of three
    back = frames_to_demonstration(frames, {"theme": "red"})
    order = [back.objects.index(o) for o in demo.objects]
    assert back.z is not None and np.allclose(back.z[:, order], demo.z) and np.allclose(back.pos[:, order], demo.pos)
