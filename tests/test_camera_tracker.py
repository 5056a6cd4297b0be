"""The camera tracker (sim/camera.py, sim/detection.py, sim/calibration.py, sim/markers.py):
synthetic webcam footage rendered in pybullet (sim/film.py, the `tracker_footage` fixture) is
calibrated, tracked and compared with its ground truth, and a lesson taught from it by /record
... /stop asks what the same lesson from the ground truth asks.

There is no camera on this machine (no /dev/video*, and no v4l2loopback in the sandbox): the
camera path is tested as far as it goes without one, with CameraReader on a video file (a real
cv2.VideoCapture, grabbed on its own thread, newest frame first) and the clear error for a
missing device.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import subprocess
import sys
import threading
from pathlib import Path

import cv2
import numpy as np
import pytest
import zenoh

from agent.bus import messages as m
from agent.bus.config import loopback_config
from agent.bus.keys import Keys
from agent.bus.node import Inbox, wait_until
from sim.calibration import (
    CalibrationError,
    Intrinsics,
    TableCalibration,
    calibrate,
    chessboard_intrinsics,
)
from sim.camera import ArucoSource, CameraError, CameraReader, ImageFolderReader, VideoReader, annotate, calibrate_from
from sim.capture import frames_to_demonstration
from sim.detection import Detection, MarkerDetector, MarkerTracker, TrackParams
from sim.film import FilmCamera, tracking_errors
from sim.markers import BlockMarkers, MarkerError, TableMarkers, marker_sheet, save_sheet, sheet_items
from sim.tracker import ReplaySource, Tracker

KEYS = Keys()
SIZE = 0.05
REQUEST = "Can you move the red block around the green block?"


def _calibration(footage, n_frames=5) -> TableCalibration:
    with VideoReader(footage.video) as reader:
        return calibrate_from(reader, footage.table, n_frames=n_frames)[0]


@pytest.fixture
def footage(tracker_footage):
    return tracker_footage


def _tracked(footage, calibration, **params) -> tuple[list[m.ScenePoses], ArucoSource]:
    source = ArucoSource(VideoReader(footage.video), footage.blocks, calibration, params=TrackParams(**params))
    try:
        return list(source.frames()), source
    finally:
        source.close()


# --- calibration ----------------------------------------------------------------------------------


def test_camera_tracker_calibrates_the_table_from_its_markers(footage, tmp_path):
    cal = _calibration(footage)
    q = cal.quality
    assert q.n_markers == 4 and q.median_mm < 2.0 and q.max_mm < 5.0 and q.held_out_mm < 12.0, q
    # the camera where it was, and its focal length found from the table markers alone
    assert np.linalg.norm(cal.camera_position - footage.camera.position) < 0.02, (cal.camera_position, footage.camera.position)
    assert cal.intrinsics.source == "table markers"
    assert cal.intrinsics.camera_matrix[0, 0] == pytest.approx(footage.camera.camera_matrix[0, 0], rel=0.03)
    # a point on a block's top face maps onto its own plane, not the table's
    top = np.array([[0.1, -0.1, SIZE]])
    px = footage.camera.pixel(top[0])
    assert np.allclose(cal.image_to_table(px[None], height=SIZE)[0], top[0, :2], atol=0.002)
    assert not np.allclose(cal.image_to_table(px[None], height=0.0)[0], top[0, :2], atol=0.01)
    assert np.allclose(cal.table_to_image(top)[0], px, atol=1.0)
    cal.save(tmp_path / "table.json")
    back = TableCalibration.load(tmp_path / "table.json")
    assert np.allclose(back.homography, cal.homography) and back.quality == cal.quality


def test_camera_tracker_calibration_errors_say_what_to_do(footage, tmp_path):
    with pytest.raises(CalibrationError, match="saw 0 of the 4 table markers"):
        calibrate([{}], footage.table, (640, 480))
    (tmp_path / "bad.json").write_text('{"schema": 1, "image_size": [640, 480]}')
    with pytest.raises(CalibrationError, match="bad.json: homography is missing"):
        TableCalibration.load(tmp_path / "bad.json")
    with pytest.raises(CalibrationError, match="calibrate at this size"):
        _calibration(footage).check_size((1280, 720))


def _chessboard_pictures(k: np.ndarray) -> list[np.ndarray]:
    """A 9x6 (inner corners) chessboard of 25 mm squares seen at five angles through camera K."""
    square = 60  # pixels of the flat board image
    board = np.kron((np.indices((7, 10)).sum(axis=0) % 2) * 255, np.ones((square, square))).astype(np.uint8)
    board = cv2.copyMakeBorder(board, square, square, square, square, cv2.BORDER_CONSTANT, value=255)
    metres = 0.025 / square
    images = []
    for rx, ry in [(0.3, 0.0), (-0.3, 0.1), (0.0, 0.35), (0.2, -0.3), (-0.25, -0.2)]:
        r, _ = cv2.Rodrigues(np.array([rx, ry, 0.0]))
        t = np.array([-0.15, -0.11, 0.55])
        h = k @ np.column_stack([r[:, 0], r[:, 1], t]) @ np.diag([metres, metres, 1.0])
        images.append(cv2.warpPerspective(board, h, (640, 480), borderValue=128))
    return images


def test_camera_tracker_chessboard_intrinsics_find_the_focal_length(tmp_path, capsys):
    """Pictures of a chessboard through a known camera (drawn by OpenCV's own warp): the focal
    length comes back within 1%, in-process and through `showme tracker intrinsics`."""
    from agent.cli import main

    k = np.array([[700.0, 0, 320], [0, 700.0, 240], [0, 0, 1]])
    images = _chessboard_pictures(k)
    found = chessboard_intrinsics(images, (9, 6), 0.025)
    assert found.camera_matrix[0, 0] == pytest.approx(700, rel=0.01) and found.rms_px < 0.5
    with pytest.raises(CalibrationError, match="found in 0 of 1"):
        chessboard_intrinsics([np.full((480, 640), 128, np.uint8)], (9, 6), 0.025)
    folder = tmp_path / "board"
    folder.mkdir()
    for i, image in enumerate(images):
        cv2.imwrite(str(folder / f"{i}.png"), image)
    assert main(["tracker", "intrinsics", "--images", str(folder), "--chessboard", "9x6", "--square", "0.025",
                 "--out", str(tmp_path / "camera.json")]) == 0
    printed = capsys.readouterr().out
    fov = float(printed.split("horizontal field of view ")[1].split(" degrees")[0])
    assert fov == pytest.approx(math.degrees(2 * math.atan(320 / 700)), abs=0.5), printed
    assert Intrinsics.load(tmp_path / "camera.json").camera_matrix[0, 0] == pytest.approx(700, rel=0.01)
    assert main(["tracker", "intrinsics", "--images", str(folder), "--chessboard", "9", "--out", "x.json"]) == 2
    assert "--chessboard takes AxB, e.g. 9x6" in capsys.readouterr().err


# --- tracking the footage -------------------------------------------------------------------------


def test_camera_tracker_follows_the_blocks_within_the_targets(footage):
    """Position error median < 0.05 block and p95 < 0.15 block, yaw median < 3 degrees, on the
    frames where the block was observed; hidden frames hold the last pose seen; no jump."""
    tracked, source = _tracked(footage, _calibration(footage))
    errors = tracking_errors(tracked, footage.truth)
    covered = footage.script.hidden["red"]
    last_seen: dict[str, tuple[float, float]] = {}
    for i, got in enumerate(tracked):
        for o in got.objects:
            if o.observed:
                last_seen[o.id] = o.position[:2]
            else:
                assert o.position[:2] == last_seen[o.id], (i, o)  # held where it was last seen
            if o.id == "red" and covered[i]:
                assert not o.observed, i  # a hand over the marker: not observed
    summary = errors.summary()
    assert summary["position_median_blocks"] < 0.05 and summary["position_p95_blocks"] < 0.15, summary
    assert summary["yaw_median_deg"] < 3.0, summary
    assert errors.worst < 0.5, summary  # never an observed pose elsewhere
    seen = errors.observed
    assert seen["blue"] > 0.9 and seen["yellow"] > 0.9 and seen["green"] > 0.8, seen
    assert seen["red"] > 0.7, seen  # moving, blurred, covered for half a second
    assert source.tracker.n_unconfirmed > 0  # the printed copy of red's marker was seen, and not believed
    # every published frame has its latency and its busy time (their figures: bench/tracker.py)
    assert len(source.latency_s) == len(source.busy_s) == len(tracked), (len(source.latency_s), len(tracked))
    assert min(source.latency_s) >= 0 and min(source.busy_s) >= 0


def test_camera_tracker_never_moves_a_block_to_a_printed_copy_of_its_marker(footage):
    """Red's marker lies printed on the table far from red in two windows, one of them while a
    hand covers red: red is never published there."""
    tracked, _ = _tracked(footage, _calibration(footage))
    covered = footage.script.hidden["red"]
    assert any(shot.loose and covered[i] for i, shot in enumerate(footage.script.shots))
    n_checked = 0
    for shot, got in zip(footage.script.shots, tracked):
        for red in (o for o in got.objects if o.id == "red"):
            for _, x, y, _ in shot.loose:
                assert math.dist(red.position[:2], (x, y)) > 3 * SIZE, (shot.t, red)
                n_checked += 1
    assert n_checked >= 8


def test_camera_tracker_capture_fills_in_the_hidden_stretch(footage):
    """What a recording makes of it: the hidden stretch is the straight line between the poses
    seen either side (sim.capture), and the demonstration ends where the truth ends."""
    tracked, _ = _tracked(footage, _calibration(footage))
    first = next(i for i, f in enumerate(tracked) if {o.id for o in f.objects} == {"red", "green", "blue", "yellow"})
    binding = {"theme": "red", "landmark": "green"}
    demo = frames_to_demonstration(tracked[first:], binding)
    truth = frames_to_demonstration(footage.truth[first:], binding)
    red_seen = np.array([next(o for o in f.objects if o.id == "red").observed for f in tracked[first:]])
    hidden = np.flatnonzero(~red_seen)
    runs = np.split(hidden, np.flatnonzero(np.diff(hidden) > 1) + 1)
    gap = max(runs, key=len)  # the hand's cover
    assert gap.size > 10
    a, b = gap[0] - 1, gap[-1] + 1
    line = demo.pos[a, 0] + (demo.pos[b, 0] - demo.pos[a, 0]) * ((demo.t[gap] - demo.t[a]) / (demo.t[b] - demo.t[a]))[:, None]
    assert np.allclose(demo.pos[gap, 0], line, atol=1e-9)
    assert np.linalg.norm(demo.pos[-1] - truth.pos[-1], axis=1).max() < 0.1 * SIZE


def test_camera_tracker_a_lesson_from_the_video_asks_what_the_ground_truth_asks(footage, agent_node, tmp_path):
    """The person's path: the tracker runs on the camera, `showme chat` (embedded agent): "move the
    red block around the green block", /record, the block is pushed round, /stop; then the
    questions. The same lesson from the ground truth (replayed on scene/poses by the tracker peer
    and recorded the same way) asks the same questions, under whatever question policy the agent
    has; the truthful answers come from the ground truth."""
    from agent.client import Client
    from agent.commands.chat import chat, recorded_binding
    from agent.teacher import TruthfulTeacher
    from sim.capture import Recorder, demo_message

    calibration = _calibration(footage)
    skip = 10  # /record comes once the tracker is running: the first half second of the video
    # the ground truth's lesson, through the tracker peer and a Recorder as chat's /record ... /stop
    _, session = agent_node
    truth_demo = frames_to_demonstration(footage.truth, {"theme": "red", "landmark": "green"})
    teacher = TruthfulTeacher.from_demos([truth_demo], ("theme", "landmark"))
    answers: dict[str, str] = {}
    with Client(session, KEYS, timeout_s=60).conversation() as client, Recorder(session, KEYS) as recorder:
        (ask,) = client.say(REQUEST)
        assert ask.expects.value == "demonstration"
        recorder.start()
        with Tracker(session, ReplaySource(footage.truth[skip:]), KEYS, speed=4.0, instance="truth") as tracker:
            tracker.run()
        wait_until(lambda: recorder.n_frames >= tracker.n_published, 10, "the ground truth's frames")
        frames = list(recorder.stop_frames().frames)
        turns = client.show(demo_message(frames_to_demonstration(frames, recorded_binding(frames))))
        truth_said = [t.text for t in turns if t.text]
        n_questions = 0
        while turns[-1].act.value == "ask_confirm":
            n_questions += 1
            text = turns[-1].text
            answers[text] = teacher.reply(turns[-1].question)
            turns = client.say(answers[text])
            if turns[-1].act.value == "ask_confirm":
                truth_said += [t.text for t in turns if t.text]
    assert n_questions >= 1, truth_said

    # the camera's lesson, typed into `showme chat`, the tracker peer connected to it
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    out = io.StringIO()

    def said() -> list[str]:
        return [line[len("agent: "):] for line in out.getvalue().splitlines() if line.startswith("agent: ")]

    def lines():
        yield REQUEST
        with zenoh.open(loopback_config(connect=[endpoint])) as tracker_session:
            source = ArucoSource(VideoReader(footage.video), footage.blocks, calibration)
            try:
                with Tracker(tracker_session, source, KEYS, speed=4.0, instance="camera") as tracker:
                    wait_until(lambda: tracker._publisher.matching_status.matching, 20, "the chat's recorder")
                    assert tracker.run(max_frames=skip) == skip  # the tracker runs before /record...
                    yield "/record"
                    tracker.run()  # ... and goes on from the next frame of the video
                    assert tracker.n_published == len(footage.truth)
            finally:
                source.close()
        yield "/stop"
        # answer as for the ground truth, all but the last question (its answer would start performing)
        answered = 0
        while said()[-1] in answers and answered < n_questions - 1:
            answered += 1
            yield answers[said()[-1]]

    assert chat(lines(), out, config=loopback_config(listen=[endpoint]), store_path=tmp_path / "c.db",
                timeout_s=60) == 0
    text = out.getvalue().splitlines()
    assert any(line.startswith("chat: recorded ") for line in text), text
    # the same opening question, about the same first patterns; which further patterns decide
    # something depends on the noise (a perfect circle never moves toward or away, a tracked one
    # does now and then), so the rest may differ
    why = "\n".join(text + ["--- the ground truth:"] + truth_said)
    opening = ("So around means: the green block is always stationary, and the red block is always moving, is always "
               "about the same distance from the green block")
    assert said()[1].startswith(opening) and truth_said[0].startswith(opening), why


def _free_port() -> int:
    from agent.bus.config import free_port

    return free_port()


# --- the filter, on detections made by hand -----------------------------------------------------


@pytest.fixture
def exact():
    """(blocks, calibration, detection maker) for a camera with no noise: detections are the
    exact projections of a block's marker at (x, y, yaw)."""
    camera = FilmCamera()
    table = TableMarkers.rectangle(0.8, 0.5)
    blocks = BlockMarkers.of(["red", "green"])
    obs = {mk.marker: np.array([camera.pixel((x, y, 0.0)) for x, y in mk.corners()]) for mk in table.markers}
    cal = calibrate([obs], table, (camera.width, camera.height))

    def detection(marker, x, y, yaw, *, size=0.04, height=SIZE, mirror=False):
        h = size / 2
        local = np.array([[-h, h], [h, h], [h, -h], [-h, -h]])
        if mirror:
            local = local[::-1]
        c, s = math.cos(yaw), math.sin(yaw)
        pts = local @ np.array([[c, s], [-s, c]]) + (x, y)
        return Detection(marker, np.array([camera.pixel((px, py, height)) for px, py in pts]))

    return blocks, cal, detection


def test_camera_tracker_filter_pose_from_exact_detections(exact):
    blocks, cal, det = exact
    tracker = MarkerTracker(blocks, cal, TrackParams(confirm_frames=1))
    frame = tracker.update(0.0, [det(0, 0.12, -0.07, 0.6), det(1, -0.2, 0.1, -2.5)])
    red, green = frame.objects
    assert red.position == pytest.approx((0.12, -0.07, SIZE / 2), abs=1e-3) and red.yaw == pytest.approx(0.6, abs=0.01)
    assert green.position[:2] == pytest.approx((-0.2, 0.1), abs=1e-3) and green.yaw == pytest.approx(-2.5, abs=0.01)
    assert red.orientation == pytest.approx((0, 0, math.sin(0.3), math.cos(0.3)), abs=0.01) and red.observed


@pytest.mark.parametrize("bad,counter", [
    (dict(size=0.06), "n_misshapen"),  # not the printed size: a block held up, another marker
    (dict(height=0.35), "n_misshapen"),  # held up high: nearer the camera, bigger (a lift of a few cm is not seen)
    (dict(mirror=True), "n_misshapen"),  # mirrored: not a marker seen from above
])
def test_camera_tracker_filter_rejects_what_is_not_the_marker_on_its_block(exact, bad, counter):
    blocks, cal, det = exact
    tracker = MarkerTracker(blocks, cal, TrackParams(confirm_frames=1))
    tracker.update(0.0, [det(0, 0.0, 0.0, 0.0)])
    frame = tracker.update(0.05, [det(0, 0.01, 0.0, 0.0, **bad)])
    assert getattr(tracker, counter) == 1 and frame.objects[0].position[:2] == pytest.approx((0.0, 0.0), abs=1e-3)
    assert not frame.objects[0].observed


def test_camera_tracker_filter_holds_ignores_false_jumps_and_follows_a_carried_block(exact):
    blocks, cal, det = exact
    dt = 1 / 30
    tracker = MarkerTracker(blocks, cal)  # confirm_frames 3, jump_frames 8
    t = 0.0
    for k in range(3):  # first sight: believed after confirm_frames frames
        frame = tracker.update(t, [det(0, 0.0, 0.0, 0.0)])
        t += dt
        assert len(frame.objects) == (k == 2)
    assert frame.objects[0].observed and frame.objects[0].position[:2] == pytest.approx((0, 0), abs=1e-3)
    # a copy of the marker far away for 2 frames while red is covered: never believed
    for _ in range(2):
        frame = tracker.update(t, [det(0, 0.35, 0.2, 0.0)])
        t += dt
        assert not frame.objects[0].observed and frame.objects[0].position[:2] == pytest.approx((0, 0), abs=1e-3)
    # while red itself is in view, a copy elsewhere is ignored however long it stays
    for _ in range(20):
        frame = tracker.update(t, [det(0, 0.35, 0.2, 0.0), det(0, 0.002, 0.0, 0.0)])
        t += dt
    assert frame.objects[0].observed and frame.objects[0].position[:2] == pytest.approx((0.002, 0), abs=1e-3)
    # covered for half a second and carried 20 cm: moved there after confirm_frames sightings
    t += 0.5
    for k in range(3):
        frame = tracker.update(t, [det(0, 0.2, 0.0, 0.0)])
        t += dt
        assert frame.objects[0].observed == (k == 2)
    assert frame.objects[0].position[:2] == pytest.approx((0.2, 0), abs=1e-3) and tracker.n_moved == 1
    # a marker read at a place the block cannot have reached in the time: after jump_frames
    for k in range(8):
        frame = tracker.update(t, [det(0, -0.35, -0.2, 0.0)])
        t += dt
        assert frame.objects[0].observed == (k == 7)
    assert frame.objects[0].position[:2] == pytest.approx((-0.35, -0.2), abs=1e-3)
    assert {o.id for o in frame.objects} == {"red"}  # green never seen, never published


def test_camera_tracker_params_are_checked():
    with pytest.raises(ValueError, match="'confirm_frames'"):
        TrackParams(confirm_frames=0)
    with pytest.raises(ValueError, match="'max_speed_m_s'"):
        TrackParams(max_speed_m_s=-1)


# --- files: blocks, layouts, sheets ---------------------------------------------------------------


@pytest.mark.parametrize("doc,match", [
    ({"blocks": [{"marker": 0, "id": "red"}, {"marker": 0, "id": "green"}]}, r"blocks\[1\]\.marker 0 is also on 'red'"),
    ({"blocks": [{"marker": 0, "id": "Red", "colour": "red"}]}, r"blocks\[0\]\.id must be lower-case"),
    ({"blocks": [{"marker": 50, "id": "red"}]}, r"blocks\[0\]\.marker must be an integer from 0 to 49"),
    ({"blocks": [{"marker": 0, "id": "cup"}]}, r"blocks\[0\]\.colour is missing"),
    ({"blocks": [{"marker": 0, "id": "red", "colour": "red", "weight": 1}]}, r"blocks\[0\]\.weight: unknown field"),
    ({"dictionary": "5x5_9", "blocks": []}, "unknown ArUco dictionary '5x5_9'"),
    ({"blocks": [{"marker": 0, "id": "red", "marker_size": 0.06}]}, r"marker_size must be > 0 and at most"),
])
def test_camera_tracker_blocks_file_errors_name_the_field(tmp_path, doc, match):
    path = tmp_path / "blocks.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(MarkerError, match=match):
        BlockMarkers.load(path)


def test_camera_tracker_calibrates_with_a_layout_file_and_given_intrinsics(footage, tmp_path, capsys):
    """A layout file instead of --rectangle, and the camera's own intrinsics instead of the
    estimate: the same table."""
    from agent.cli import main

    (tmp_path / "layout.json").write_text(json.dumps(footage.table.to_json()))
    assert TableMarkers.load(tmp_path / "layout.json") == footage.table
    k = footage.camera.camera_matrix
    Intrinsics((640, 480), k, np.zeros(5), "chessboard").save(tmp_path / "camera.json")
    assert main(["tracker", "calibrate", "--video", str(footage.video), "--layout", str(tmp_path / "layout.json"),
                 "--intrinsics", str(tmp_path / "camera.json"), "--frames", "3", "--out", str(tmp_path / "t.json")]) == 0
    assert "(chessboard)" in capsys.readouterr().out
    cal = TableCalibration.load(tmp_path / "t.json")
    assert np.allclose(cal.intrinsics.camera_matrix, k) and np.linalg.norm(cal.camera_position - footage.camera.position) < 0.01
    (tmp_path / "bad.json").write_text('{"markers": [{"marker": 46, "x": 0.1}]}')
    assert main(["tracker", "calibrate", "--video", str(footage.video), "--layout", str(tmp_path / "bad.json"),
                 "--out", str(tmp_path / "t2.json")]) == 2
    assert r"bad.json: markers[0].y is missing" in capsys.readouterr().err


@pytest.mark.parametrize("make,match", [
    (lambda d: VideoReader(d / "none.mp4"), "none.mp4: no such video file"),
    (lambda d: VideoReader(d / "empty.mp4"), "not a video OpenCV can read"),
    (lambda d: ImageFolderReader(d / "none"), "no such folder"),
    (lambda d: ImageFolderReader(d), "no images"),
])
def test_camera_tracker_readers_say_what_is_wrong(tmp_path, make, match):
    (tmp_path / "empty.mp4").write_bytes(b"not a video")
    with pytest.raises(CameraError, match=match):
        make(tmp_path)


def test_camera_tracker_blocks_file_round_trip_and_table_corners(tmp_path):
    blocks = BlockMarkers.of(["red", "cup:blue"], size=0.06)
    blocks.save(tmp_path / "b.json")
    back = BlockMarkers.load(tmp_path / "b.json")
    assert back == blocks and back.by_marker[1].colour == "blue" and back.blocks[0].marker_size == pytest.approx(0.048)
    with pytest.raises(MarkerError, match="say its colour"):
        BlockMarkers.of(["cup"])
    corners = TableMarkers.rectangle(0.8, 0.5).by_marker[48].corners()  # north-east, 8 cm
    assert np.allclose(corners, [[0.36, 0.29], [0.44, 0.29], [0.44, 0.21], [0.36, 0.21]])


def test_camera_tracker_sheet_prints_markers_at_their_size(tmp_path):
    """The PNG sheet carries its dpi, and each marker on it is found by the detector with the
    printed size in pixels (40 mm at 150 dpi = 236 px)."""
    blocks = BlockMarkers.of(["red", "green", "blue", "yellow", "orange", "purple"])
    table = TableMarkers.rectangle(0.8, 0.5)
    pages = marker_sheet(sheet_items(blocks, table), dpi=150)
    paths = save_sheet(pages, tmp_path / "sheet.png", dpi=150)
    found = {}
    for path in paths:
        image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        assert image.shape == (1754, 1240)  # A4 at 150 dpi
        for d in MarkerDetector("4x4_50").detect(image):
            found[d.marker] = np.linalg.norm(d.corners[1] - d.corners[0])
    assert set(found) == set(range(6)) | {46, 47, 48, 49}
    assert found[0] == pytest.approx(0.04 / 0.0254 * 150, abs=2) and found[46] == pytest.approx(0.08 / 0.0254 * 150, abs=2)
    pdf = save_sheet(pages, tmp_path / "sheet.pdf", dpi=150)[0].read_bytes()
    assert pdf.startswith(b"%PDF") and f"/Count {len(pages)}".encode() in pdf


# --- readers, the command, the camera path --------------------------------------------------------


def test_camera_tracker_image_folder_and_video_give_the_same_poses(footage, tmp_path):
    cal = _calibration(footage)
    folder = tmp_path / "frames"
    folder.mkdir()
    with VideoReader(footage.video) as reader:
        for frame in reader:
            if frame.index >= 12:
                break
            cv2.imwrite(str(folder / f"frame{frame.index:04d}.png"), frame.image)
    from_video = list(ArucoSource(VideoReader(footage.video), footage.blocks, cal).frames())[:12]
    from_folder = list(ArucoSource(ImageFolderReader(folder, fps=20), footage.blocks, cal).frames())
    assert from_folder == from_video


def test_camera_tracker_camera_reader_hands_over_the_newest_frame(footage):
    """CameraReader on a video file (this machine has no camera): a real cv2.VideoCapture
    grabbed on its own thread as fast as it comes; the reader is live, times frames by the
    clock and drops what it had no time for."""
    reader = CameraReader(str(footage.video))
    got = []
    try:
        while (frame := reader.read()) is not None:
            got.append(frame)
            threading.Event().wait(0.03)  # a busy tracker: the grabber runs ahead
    finally:
        reader.close()
    assert reader.is_live and got and all(b.index > a.index and b.t > a.t for a, b in zip(got, got[1:]))
    assert got[-1].index == len(footage.truth) - 1 and reader.n_dropped > 0
    assert len(got) + reader.n_dropped == len(footage.truth)


def test_camera_tracker_without_a_camera_is_a_clear_error(footage, tmp_path, capsys):
    from agent.cli import main

    with pytest.raises(CameraError, match="no camera at /dev/video7"):
        CameraReader(7)
    cal_path = tmp_path / "table.json"
    _calibration(footage).save(cal_path)
    assert main(["tracker", "--camera", "7", "--calibration", str(cal_path), "--blocks",
                 str(footage.blocks_path)]) == 2
    assert "showme tracker: no camera at /dev/video7" in capsys.readouterr().err
    assert main(["tracker", "--video", str(footage.video)]) == 2
    assert "a camera needs --calibration and --blocks" in capsys.readouterr().err
    assert main(["tracker", "--replay", "x.csv", "--blocks", str(footage.blocks_path)]) == 2
    assert "--blocks go with --camera, --video or --images" in capsys.readouterr().err


def test_camera_tracker_tools_blocks_markers_calibrate(footage, tmp_path, capsys):
    from agent.cli import main

    assert main(["tracker", "blocks", "red", "green", "blue", "yellow", "--out", str(tmp_path / "b.json")]) == 0
    assert BlockMarkers.load(tmp_path / "b.json") == footage.blocks
    assert main(["tracker", "markers", "--blocks", str(tmp_path / "b.json"), "--rectangle", "0.8x0.5",
                 "--out", str(tmp_path / "sheet.pdf")]) == 0
    assert (tmp_path / "sheet.pdf").read_bytes().startswith(b"%PDF")
    capsys.readouterr()
    assert main(["tracker", "calibrate", "--video", str(footage.video), "--rectangle", "0.8x0.5", "--frames", "5",
                 "--out", str(tmp_path / "table.json"), "--picture", str(tmp_path / "check.png")]) == 0
    out = capsys.readouterr().out
    assert out.startswith("reprojection error on the table: median ") and " mm, max " in out
    figures = json.loads(out.strip().splitlines()[-1])
    assert figures["n_markers"] == 4 and figures["median_mm"] < 2.0
    assert TableCalibration.load(tmp_path / "table.json").quality.median_mm == figures["median_mm"]
    assert cv2.imread(str(tmp_path / "check.png")).shape == (480, 640, 3)
    assert main(["tracker", "calibrate", "--video", str(footage.video), "--out", str(tmp_path / "t.json")]) == 2
    assert "--rectangle WxD or --layout FILE" in capsys.readouterr().err


def test_camera_tracker_command_publishes_a_video_on_scene_poses(footage, zenoh_endpoint, tmp_path):
    """The installed script: `showme tracker --video FILE --calibration table.json --blocks
    blocks.json` publishes one frame per video frame as the tracker role."""
    cal_path = tmp_path / "table.json"
    _calibration(footage).save(cal_path)
    picture = tmp_path / "last.png"
    with zenoh.open(loopback_config(listen=[zenoh_endpoint])) as session, \
            Inbox(session, KEYS.scene_poses(), maxlen=1000) as inbox:
        proc = subprocess.run([str(Path(sys.executable).with_name("showme")), "tracker", "--video", str(footage.video),
                               "--calibration", str(cal_path), "--blocks", str(footage.blocks_path), "--speed", "3",
                               "--picture", str(picture), "--connect", zenoh_endpoint, "--instance", "cam"],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        assert proc.stdout.strip() == str(len(footage.truth))
        wait_until(lambda: inbox.n_received >= len(footage.truth), 10, "the video's frames")
        got = [i.message(m.ScenePoses) for i in inbox.drain()]
    assert {e.source for e in got} == {"tracker/cam"}
    last = {o.id: o for o in got[-1].data.objects}
    truth = {o.id: o for o in footage.truth[-1].objects}
    assert set(last) == set(truth)
    assert all(math.dist(last[k].position[:2], truth[k].position[:2]) < 0.1 * SIZE for k in truth)
    assert "block-frames not observed" in proc.stderr
    assert cv2.imread(str(picture)).shape == (480, 640, 3)


def test_camera_tracker_annotates_a_frame(footage):
    cal = _calibration(footage)
    with VideoReader(footage.video) as reader:
        frame = next(iter(reader))
    detections = MarkerDetector("4x4_50").detect(frame.image)
    poses = MarkerTracker(footage.blocks, cal, TrackParams(confirm_frames=1)).update(0.0, detections)
    out = annotate(frame.image, detections, poses, cal, footage.blocks)
    assert out.shape == frame.image.shape and np.abs(out.astype(int) - frame.image).sum() > 0
    assert Intrinsics.from_json(cal.intrinsics.to_json()).fov_deg == pytest.approx(cal.intrinsics.fov_deg)
