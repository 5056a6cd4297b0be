"""Demonstration capture (sim/capture.py): the pure checks, and recording off the bus."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from agent.bus import messages as m
from agent.bus.keys import Keys
from agent.bus.node import wait_until
from agent.core.concepts import DemoError
from sim.capture import START_FRAME_MAX_AGE_S, Capture, Recorder, frames_to_demonstration, publish_demo, wait_demo

BINDING = {"theme": "red", "landmark": "green"}


def _frame(t, red_xy, green_xy=(0.1, 0.0), extra=None):
    objs = [m.ObjectPose(id="red", colour="red", size=0.05, position=(*red_xy, 0.025), yaw=0.1),
            m.ObjectPose(id="green", colour="green", size=0.05, position=(*green_xy, 0.025), yaw=0.0)]
    if extra:
        objs.append(m.ObjectPose(id=extra, colour="blue", size=0.05, position=(0.3, 0.3, 0.025), yaw=0.0))
    return m.ScenePoses(t=t, objects=tuple(objs))


def _slide(n=10, dist=0.2):
    return [_frame(i / 30, (-0.2, dist * i / (n - 1))) for i in range(n)]


def test_capture_drops_duplicate_and_out_of_order_frames():
    frames = _slide(5)
    cap = Capture()
    kept = cap.extend([frames[0], frames[1], frames[1], frames[3], frames[2], frames[4]])
    assert kept == 4
    assert [f.t for f in cap.frames] == [frames[i].t for i in (0, 1, 3, 4)]
    assert (cap.n_duplicate, cap.n_out_of_order) == (1, 1)


@pytest.mark.parametrize("kwargs,n_kept", [({"max_frames": 4}, 4), ({"max_seconds": 0.1}, 4)])
def test_capture_caps_the_length(kwargs, n_kept):
    cap = Capture(**kwargs)
    cap.extend(_slide(10))
    assert len(cap.frames) == n_kept and cap.n_over_cap == 10 - n_kept and cap.is_full


def test_capture_frames_become_a_demonstration():
    demo = frames_to_demonstration(_slide(10) + [_slide(10)[3]], BINDING)
    assert demo.objects == ("red", "green") and demo.binding == BINDING
    assert demo.n_frames == 10 and demo.t[0] == 0.0
    assert np.allclose(demo.pos[-1, 0], [-0.2, 0.2]) and np.allclose(demo.yaw[:, 0], 0.1)
    assert demo.block_size == 0.05


def _unturned(frames, *, keep=()):
    """The frames with no yaw and no orientation on any pose but those of the ids in `keep`."""
    import dataclasses

    return [m.ScenePoses(t=f.t, objects=tuple(o if o.id in keep else dataclasses.replace(o, yaw=None, orientation=None)
                                              for o in f.objects)) for f in frames]


def test_capture_without_yaw_shows_no_orientations():
    """Poses that say nothing of how a block is turned (a client that sends no yaw or
    orientation, a trajectory CSV without a yaw column) make a demonstration without
    orientations (yaw None), not one of blocks all at yaw 0; one block's yaw is not enough."""
    import math

    assert frames_to_demonstration(_unturned(_slide(10)), BINDING).yaw is None
    assert frames_to_demonstration(_unturned(_slide(10), keep=("red",)), BINDING).yaw is None  # a mix: none
    wire = [m.decode(m.encode(f)).data for f in _unturned(_slide(10))]
    assert all(o.yaw is None and o.orientation is None for f in wire for o in f.objects)
    assert frames_to_demonstration(wire, BINDING).yaw is None
    # an orientation without a yaw still shows it: the heading about z is read off the quaternion
    q = (0.0, 0.0, math.sin(0.35), math.cos(0.35))
    turned = [m.ScenePoses(t=f.t, objects=tuple(m.ObjectPose(id=o.id, colour=o.colour, size=o.size, position=o.position,
                                                             orientation=q) for o in f.objects)) for f in _slide(10)]
    assert np.allclose(frames_to_demonstration(turned, BINDING).yaw, 0.7)
    with pytest.raises(m.MessageError, match="not all zeros"):
        m.from_json(m.ScenePoses, {"t": 0, "objects": [{"id": "red", "colour": "red", "size": 0.05,
                                                        "position": [0, 0, 0.025], "orientation": [0, 0, 0, 0]}]})


def test_a_demonstration_keeps_or_lacks_orientations_through_its_demo_message():
    """sim.capture.demo_message and back over the wire (what `showme chat --demo FILE.csv` and
    the lesson send): a demonstration without orientations arrives without them, one with them
    keeps them."""
    from agent.core.concepts import Demonstration
    from sim.capture import demo_from_message, demo_message

    turned = frames_to_demonstration(_slide(10), BINDING)
    plain = Demonstration(t=turned.t, pos=turned.pos, objects=turned.objects, binding=turned.binding,
                          block_size=turned.block_size)
    for shown in (turned, plain):
        env = m.decode(m.encode(demo_message(shown)), max_bytes=m.DEMO_MAX_BYTES, expect=m.DemoMessage)
        back = demo_from_message(env.data)
        assert (back.yaw is None) == (shown.yaw is None) and np.allclose(back.pos, shown.pos)
    assert np.allclose(demo_from_message(demo_message(turned)).yaw, turned.yaw)


def test_capture_keeps_heights_only_when_a_block_left_the_table():
    assert frames_to_demonstration(_slide(10), BINDING).z is None  # everything rested on the table
    # red is picked up, carried over green and put on it: the heights are kept, and lifting is motion
    path = [(-0.1, 0.0, 0.025), (-0.1, 0.0, 0.09), (0.0, 0.0, 0.13), (0.1, 0.0, 0.13), (0.1, 0.0, 0.075)]
    frames = []
    for i, xyz in enumerate(path):
        red = m.ObjectPose(id="red", colour="red", size=0.05, position=xyz)
        green = m.ObjectPose(id="green", colour="green", size=0.05, position=(0.1, 0.0, 0.025))
        frames.append(m.ScenePoses(t=i / 30, objects=(red, green)))
    demo = frames_to_demonstration(frames, BINDING)
    assert demo.z is not None and np.allclose(demo.z[:, 0], [p[2] for p in path]) and np.allclose(demo.z[:, 1], 0.025)
    lift_only = [m.ScenePoses(t=i / 30, objects=(m.ObjectPose(id="red", colour="red", size=0.05, position=(0.0, 0.0, z)),
                                                  m.ObjectPose(id="green", colour="green", size=0.05,
                                                               position=(0.1, 0.0, 0.025))))
                 for i, z in enumerate([0.025, 0.04, 0.06, 0.08, 0.06])]
    assert frames_to_demonstration(lift_only, BINDING).z is not None  # moved only up and down: still shown


def test_capture_keeps_unbound_objects_present_throughout():
    frames = [_frame(i / 30, (-0.2, 0.02 * i), extra="blue") for i in range(5)]
    assert frames_to_demonstration(frames, BINDING).objects == ("red", "green", "blue")
    frames[2] = _frame(frames[2].t, (-0.2, 0.04))  # blue missing once: left out
    assert frames_to_demonstration(frames, BINDING).objects == ("red", "green")


def test_capture_fills_in_what_a_camera_did_not_see_as_a_straight_line():
    """A hand covered red's marker for frames 3..6: the tracker held the pose it last saw
    (observed false); the demonstration has red moving at constant speed across the gap, as the
    noise handling expects of a tracking gap, not standing still and then leaping."""
    import math

    frames = []
    for i in range(10):
        seen = not 3 <= i <= 6
        x = -0.2 + 0.02 * (i if seen else 2)  # held at frame 2's pose while hidden
        yaw = math.pi - 0.05 + 0.01 * (i if seen else 2)  # crosses +-pi between frames 4 and 5
        red = m.ObjectPose(id="red", colour="red", size=0.05, position=(x, 0.0, 0.025),
                           yaw=math.atan2(math.sin(yaw), math.cos(yaw)), observed=seen)
        green = m.ObjectPose(id="green", colour="green", size=0.05, position=(0.1, 0.0, 0.025), yaw=0.0)
        frames.append(m.ScenePoses(t=i / 30, objects=(red, green)))
    demo = frames_to_demonstration(frames, BINDING)
    assert np.allclose(demo.pos[:, 0, 0], -0.2 + 0.02 * np.arange(10))
    turned = np.unwrap(demo.yaw[:, 0])
    assert np.allclose(np.diff(turned), 0.01)  # the short way round, through +-pi
    assert np.allclose(demo.pos[:, 1], [0.1, 0.0])
    # hidden at the end: the last pose seen is held
    frames[-1] = m.ScenePoses(t=frames[-1].t, objects=(
        m.ObjectPose(id="red", colour="red", size=0.05, position=(0.5, 0.0, 0.025), yaw=0.0, observed=False),
        frames[-1].objects[1]))
    held = frames_to_demonstration(frames, BINDING).pos[:, 0, 0]
    assert held[-1] == held[-2] == pytest.approx(-0.2 + 0.02 * 8)


def test_a_gap_in_a_recording_without_orientations_is_filled_without_any():
    """A camera that saw no orientations lost red for frames 3..6: the gap is filled as a straight
    line and the demonstration still shows no orientations (yaw None, not blocks at yaw 0);
    fill_unobserved takes and gives back no yaw for it."""
    from sim.capture import fill_unobserved

    frames = []
    for i in range(10):
        seen = not 3 <= i <= 6
        red = m.ObjectPose(id="red", colour="red", size=0.05, position=(-0.2 + 0.02 * (i if seen else 2), 0.0, 0.025),
                           observed=seen)
        green = m.ObjectPose(id="green", colour="green", size=0.05, position=(0.1, 0.0, 0.025))
        frames.append(m.ScenePoses(t=i / 30, objects=(red, green)))
    demo = frames_to_demonstration(frames, BINDING)
    assert demo.yaw is None and np.allclose(demo.pos[:, 0, 0], -0.2 + 0.02 * np.arange(10))
    t = np.arange(4) / 30
    observed = np.array([[True], [False], [False], [True]])
    pos, yaw, z = fill_unobserved(t, observed, np.array([[[0.0, 0.0]]] * 3 + [[[0.3, 0.0]]]), None, np.full((4, 1), 0.025))
    assert yaw is None and np.allclose(pos[:, 0, 0], [0.0, 0.1, 0.2, 0.3]) and np.allclose(z, 0.025)


@pytest.mark.parametrize("frames,binding,match", [
    (_slide(2), BINDING, "too short"),
    ([_frame(i / 30, (-0.2, 0.001 * i)) for i in range(10)], BINDING, "nothing moved"),
    (_slide(10), {"theme": "red", "landmark": "yellow"}, "'yellow' .*missing from frame 0"),
    (_slide(10), {}, "no binding"),
])
def test_capture_unusable_demos_say_what_is_wrong(frames, binding, match):
    with pytest.raises(DemoError, match=match):
        frames_to_demonstration(frames, binding)


def test_capture_recorder_between_start_and_stop(zenoh_pair):
    server, client = zenoh_pair
    keys = Keys()
    pub = server.declare_publisher(keys.scene_poses())
    now = [100.0]
    with Recorder(client, keys, clock=lambda: now[0]) as rec:
        wait_until(lambda: pub.matching_status.matching, what="the recorder's subscriber")
        pub.put(m.encode(_frame(5.0, (0.4, 0.4))))  # long before start: not recorded
        wait_until(lambda: rec.n_seen == 1, what="the first publication")
        now[0] += START_FRAME_MAX_AGE_S + 0.1
        rec.start()
        for f in _slide(12):
            pub.put(m.encode(f))
        pub.put(b"not a frame")
        wait_until(lambda: rec.n_frames == 13, what="13 publications")
        demo = rec.stop(BINDING)
        assert demo.n_frames == 12 and np.allclose(demo.pos[0, 0], [-0.2, 0.0])
        with pytest.raises(DemoError, match="without start"):
            rec.stop(BINDING)
        # The scene at rest, published a second before start(), opens the recording: the first
        # frame that comes after start() may already show the block on its way.
        pub.put(m.encode(_frame(9.0, (0.4, 0.4))))
        wait_until(lambda: rec.n_seen == 15, what="the frame at rest")
        now[0] += 1.0
        rec.start()
        assert rec.n_frames == 1
        for f in _slide(12, dist=0.3):
            pub.put(m.encode(dataclasses.replace(f, t=f.t + 10.0, objects=tuple(
                dataclasses.replace(o, position=(0.4, 0.4 + o.position[1], o.position[2])) if o.id == "red" else o
                for o in f.objects))))
        wait_until(lambda: rec.n_frames == 13, what="the seed and 12 publications")
        demo = rec.stop(BINDING)
        assert demo.n_frames == 13 and np.allclose(demo.pos[0, 0], [0.4, 0.4]) and np.allclose(demo.pos[-1, 0], [0.4, 0.7])
        assert demo.t[1] == pytest.approx(1.0)
        # ... unless the recording shows another source (or a clock that restarted): then the
        # opening frame is not the scene the recording starts from, and only what came after counts.
        for seed in (m.encode(_frame(9.0, (0.4, 0.4)), source="tracker/other"), m.encode(_frame(99.0, (0.4, 0.4)))):
            n = rec.n_seen
            pub.put(seed)
            wait_until(lambda: rec.n_seen == n + 1, what="the opening frame")
            rec.start()
            for f in _slide(12):
                pub.put(m.encode(f))
            wait_until(lambda: rec.n_frames == 13, what="the seed and 12 publications")
            demo = rec.stop(BINDING)
            assert demo.n_frames == 12 and np.allclose(demo.pos[0, 0], [-0.2, 0.0])
    pub.undeclare()


def test_a_recording_takes_the_frames_of_one_source(zenoh_pair):
    """The built-in simulator publishes its scene at rest once a second while a tracker replays a
    recording on the same key (`showme lesson`): the recording is the tracker's frames alone, not
    the two clocks interleaved (the simulator's later t made every tracker frame after it 'out of
    order'); start(source=...) records one source by name."""
    server, client = zenoh_pair
    keys = Keys()
    pub = server.declare_publisher(keys.scene_poses())
    rest = m.encode(_frame(40.0, (0.4, 0.4)), source="sim/x")
    with Recorder(client, keys) as rec:
        wait_until(lambda: pub.matching_status.matching, what="the recorder's subscriber")
        pub.put(rest)  # the scene at rest just before start(): not the tracker's start
        wait_until(lambda: rec.n_seen == 1, what="the frame at rest")
        for source in (None, "tracker/y"):
            n0 = rec.n_seen
            rec.start(source=source)
            for i, f in enumerate(_slide(12)):
                pub.put(m.encode(f, source="tracker/y"))
                if i % 4 == 1:
                    pub.put(m.encode(_frame(41.0 + i, (0.4, 0.4)), source="sim/x"))
            wait_until(lambda: rec.n_seen == n0 + 15, what="15 publications")
            if source is not None:
                assert rec.n_frames == 1 + 12  # the tracker's: its last frame (the round before) and 12
            demo = rec.stop(BINDING)
            assert demo.n_frames == 12 and rec.n_other_source == 3, (source, demo.n_frames)
            assert np.allclose(demo.pos[0, 0], [-0.2, 0.0]) and np.allclose(demo.pos[-1, 0], [-0.2, 0.2])
        rec.start(source="sim/x")  # the simulator's frames alone, opened by its last one
        for f in _slide(6):
            pub.put(m.encode(f, source="tracker/y"))
        pub.put(m.encode(_frame(60.0, (0.4, 0.4)), source="sim/x"))
        wait_until(lambda: rec.n_frames == 2, what="the simulator's frames")
        assert [f.t for f in rec.stop_frames().frames] == [50.0, 60.0]
    pub.undeclare()


def test_the_lesson_records_the_tracker_not_the_simulator_at_rest(zenoh_pair):
    """`showme lesson`'s replay runs with the embedded simulator peer on the bus, publishing its
    scene at rest: the demonstration has the recording's frames, every one of them, and none of
    the simulator's (whose clock, once it has moved blocks, is ahead of the recording's: its
    frames made the tracker's that followed them 'out of order')."""
    from agent import realdata
    from agent.commands.lesson import _replay
    from sim.peer import SimPeer
    from sim.tracker import real_demo_frames
    from sim.world import World

    server, client = zenoh_pair
    keys = Keys()
    selector = "SlideAround:Session1:0"
    frames, _ = real_demo_frames(realdata.default_path(), selector, BINDING)
    with SimPeer(server, World(), keys, instance="lesson", idle_poses_s=0.05):
        from sim.remote import RemoteWorld

        moves = RemoteWorld(client, keys).execute([{"op": "move", "obj": "red", "x": -0.15, "y": y}
                                                   for y in (0.35, -0.35, 0.35, 0.0)])
        assert moves.is_ok and moves.t[-1] > frames[-1].t  # the simulator's clock is past the recording's end
        demo = _replay(client, keys, str(realdata.default_path()), selector, speed=8.0)
    shown = frames_to_demonstration(frames, BINDING)
    assert demo.n_frames == shown.n_frames
    assert np.allclose(demo.pos, shown.pos) and np.allclose(demo.t, shown.t)


def test_capture_whole_demo_from_the_demo_key(zenoh_pair):
    import threading

    server, client = zenoh_pair
    keys = Keys()
    out = {}
    thread = threading.Thread(target=lambda: out.setdefault("demo", wait_demo(client, keys, "s1", timeout_s=10)))
    thread.start()
    pub = server.declare_publisher(keys.demo("s1"))
    wait_until(lambda: pub.matching_status.matching, what="the demo subscriber")
    pub.undeclare()
    frames = [_frame(i / 30, (-0.2, 0.3 * i / 3000)) for i in range(4500)]  # larger than 1 MiB
    assert len(m.encode(m.DemoMessage(frames=tuple(frames), binding=BINDING))) > m.MAX_BYTES
    publish_demo(server, keys, "s1", frames, BINDING)
    thread.join(15)
    assert out["demo"].n_frames == 4500 and out["demo"].source == "demo/s1"


def test_capture_too_short_is_said_in_plain_words():
    """The reason reaches the person in the agent's reply: counts in words, no bookkeeping terms."""
    with pytest.raises(DemoError) as err:
        frames_to_demonstration([], BINDING)
    assert str(err.value) == "the demonstration is too short: no usable frames, and I need at least 3"
    repeated = _slide(2) + _slide(2)[-1:]  # the last frame twice: one repeat left out
    with pytest.raises(DemoError) as err:
        frames_to_demonstration(repeated, BINDING)
    assert str(err.value).endswith("2 usable frames, and I need at least 3 (I left out 1 repeated frame)")
    assert "cap" not in str(err.value)
