"""The camera tracker (docs/tracker.md) on synthetic webcam footage rendered in pybullet (sim/film.py).

Run: .venv/bin/python bench/tracker.py [--frames 90] [--repeats 3] [--skip-accuracy]

Speed: 640x480 and 1280x720 footage of 6 marked blocks (one pushed round another by a hand) is
tracked as fast as it goes, decoding, detecting, filtering and publishing every frame on zenoh
(loopback) to a subscriber in another session: frames a second (best of the repeats, wall
clock), CPU seconds per frame (both cores count), the load average, and the latency from the
frame being read to its poses received by the subscriber (median, p95). Target: >= 30 fps at
640x480 with 6 blocks on this 2-core machine.

Accuracy on held-out footage: scenes, camera poses, paths, frame rates, light and shutter that
were not used to tune anything (the detector's parameters and the filter's were set on the
test suite's footage, tests/conftest.py `tracker_footage`): calibration error, position error
(median, p95, max; block sizes, observed poses), yaw error, and how often each block was seen.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agent.bus.config import free_port, loopback_config  # noqa: E402
from agent.bus.keys import Keys  # noqa: E402
from agent.bus.messages import ScenePoses, decode  # noqa: E402
from agent.bus.node import wait_until  # noqa: E402
from sim.camera import ArucoSource, Frame, FrameReader, VideoReader, calibrate_from  # noqa: E402
from sim.film import Effects, FilmCamera, around_script, film, tracking_errors  # noqa: E402
from sim.markers import BlockMarkers, TableMarkers  # noqa: E402
from sim.tracker import Tracker  # noqa: E402

SIX = ["red", "green", "blue", "yellow", "orange", "purple"]
STILL_SIX = {"blue": (0.25, 0.18, 0.3), "yellow": (-0.3, 0.2, -0.5), "orange": (0.28, -0.16, 1.0),
             "purple": (-0.28, -0.14, 0.2)}


class _Clocked(FrameReader):
    """A reader that remembers when each frame was read, by its t."""

    def __init__(self, inner: FrameReader) -> None:
        self.inner = inner
        self.is_live = inner.is_live
        self.fps = inner.fps
        self.read_at: dict[float, float] = {}

    def read(self) -> Frame | None:
        frame = self.inner.read()
        if frame is not None:
            self.read_at[round(frame.t, 6)] = frame.grabbed_s
        return frame

    def close(self) -> None:
        self.inner.close()


def _load() -> str:
    one, five, _ = os.getloadavg()
    return f"load {one:.1f} (1 min), {five:.1f} (5 min) on {os.cpu_count()} cores"


def _speed(folder: Path, size: tuple[int, int], n_frames: int, repeats: int) -> None:
    import zenoh

    blocks = BlockMarkers.of(SIX)
    table = TableMarkers.rectangle(0.8, 0.5)
    camera = FilmCamera(width=size[0], height=size[1])
    fps = 30.0
    script = around_script(mover="red", landmark="green", still=STILL_SIX, radius=0.12, fps=fps,
                           seconds=n_frames / fps, rest_s=0.0, loose=(), dim=None)
    video = folder / f"speed-{size[0]}x{size[1]}.mp4"
    t0 = time.perf_counter()
    film(blocks, script, video, camera=camera, table=table, rng=np.random.default_rng(5))
    render_s = time.perf_counter() - t0
    with VideoReader(video) as reader:
        calibration = calibrate_from(reader, table, n_frames=3)[0]
    keys = Keys()
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    best: dict | None = None
    with zenoh.open(loopback_config(listen=[endpoint])) as pub_session, \
            zenoh.open(loopback_config(connect=[endpoint])) as sub_session:
        wait_until(lambda: list(sub_session.info.peers_zid()), 10, "loopback peers")
        for _ in range(repeats):
            received: dict[float, float] = {}
            lock = threading.Lock()

            def on_sample(sample, received=received, lock=lock) -> None:
                now = time.monotonic()
                frame = decode(sample.payload.to_bytes(), expect=ScenePoses).data
                with lock:
                    received[round(frame.t, 6)] = now

            sub = sub_session.declare_subscriber(keys.scene_poses(), on_sample)
            reader = _Clocked(VideoReader(video))
            source = ArucoSource(reader, blocks, calibration)
            try:
                with Tracker(pub_session, source, keys, speed=1e6, instance="bench") as tracker:
                    wait_until(lambda: tracker._publisher.matching_status.matching, 10, "the subscriber")
                    wall0, cpu0 = time.perf_counter(), time.process_time()
                    n = tracker.run()
                    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
                wait_until(lambda: len(received) >= n, 10, "every frame at the subscriber")
            finally:
                source.close()
                sub.undeclare()
            if best is None or n / wall > best["fps"]:
                best = {"fps": n / wall, "n": n, "cpu": cpu / n, "busy": np.array(source.busy_s),
                        "latency": np.array([received[t] - reader.read_at[t] for t in received if t in reader.read_at]),
                        "seen": len(source.last[2].objects) if source.last else 0}
    fps_best, best_n, cpu_per_frame = best["fps"], best["n"], best["cpu"]
    latencies, busy, n_blocks_seen = best["latency"], best["busy"], best["seen"]
    print(f"{size[0]}x{size[1]}, {len(SIX)} blocks ({n_blocks_seen} published in the last frame), {best_n} frames "
          f"(rendered in {render_s:.0f} s): {fps_best:.0f} frames/s (best of {repeats}), "
          f"{cpu_per_frame * 1000:.1f} ms CPU a frame ({cpu_per_frame * fps_best:.2f} cores busy), "
          f"detect+filter {np.median(busy) * 1000:.1f} ms median; "
          f"read -> received by a subscriber {np.median(latencies) * 1000:.1f} ms median, "
          f"{np.percentile(latencies, 95) * 1000:.1f} ms p95; {_load()}")


HELD_OUT = {
    # name: (camera, script keywords, effects, seed) -- none of these was used for tuning
    "counter-clockwise, camera from the south-west, 30 fps, 1/60 s": (
        FilmCamera(yaw_deg=-25.0, pitch_deg=-62.0, distance=1.0, target=(0.02, 0.02, 0.0)),
        dict(radius=0.1, turn_deg=360.0, start_deg=-90.0, fps=30.0, seconds=5.0, cover=(0.6, 0.7),
             loose=((0.1, 0.14),), centre=(0.05, -0.03)),
        Effects(exposure=0.5), 11),
    "shallow camera (40 degrees), far side of the table": (
        FilmCamera(yaw_deg=5.0, pitch_deg=-40.0, distance=1.15, target=(0.0, 0.05, 0.0)),
        dict(radius=0.13, turn_deg=-300.0, start_deg=90.0, fps=25.0, seconds=6.0, cover=(0.3, 0.42),
             centre=(0.0, 0.08)),
        Effects(exposure=0.4), 12),
    "dim room: half the light, twice the noise, a slow shutter": (
        FilmCamera(yaw_deg=30.0, pitch_deg=-58.0, distance=1.05),
        dict(radius=0.14, turn_deg=-360.0, fps=30.0, seconds=7.0, cover=None, dim=(0.0, 1.0), dim_to=0.5),
        Effects(exposure=0.7, noise_sigma=8.0), 13),
}


def _accuracy(folder: Path) -> None:
    blocks = BlockMarkers.of(SIX)
    table = TableMarkers.rectangle(0.8, 0.5)
    for name, (camera, kw, effects, seed) in HELD_OUT.items():
        script = around_script(mover="red", landmark="green", still=STILL_SIX, **kw)
        video = folder / f"held-out-{seed}.mp4"
        truth = film(blocks, script, video, camera=camera, table=table, rng=np.random.default_rng(seed),
                     effects=effects)
        with VideoReader(video) as reader:
            calibration = calibrate_from(reader, table, n_frames=5)[0]
        source = ArucoSource(VideoReader(video), blocks, calibration)
        try:
            tracked = list(source.frames())
        finally:
            source.close()
        e = tracking_errors(tracked, truth).summary()
        q = calibration.quality
        jump = e["position_max_blocks"] > 0.5  # an observed pose half a block or more off
        seen = ", ".join(f"{b} {e[f'observed_{b}']:.0%}" for b in SIX)
        print(f"held out: {name} ({len(truth)} frames at {script.fps:g} fps): calibration median {q.median_mm:.1f} mm, "
              f"max {q.max_mm:.1f} mm, held-out marker {q.held_out_mm:.1f} mm; position median "
              f"{e['position_median_blocks']:.3f}, p95 {e['position_p95_blocks']:.3f}, max {e['position_max_blocks']:.3f} "
              f"blocks; yaw median {e['yaw_median_deg']:.1f}, p95 {e['yaw_p95_deg']:.1f} degrees; "
              f"{'a FALSE JUMP' if jump else 'no false jump'}; seen: {seen}; "
              f"{source.tracker.n_unconfirmed} detections not believed")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=90, help="frames of the speed footage (default 90)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--skip-accuracy", action="store_true")
    args = parser.parse_args()
    import cv2

    print(f"OpenCV {cv2.__version__}, {cv2.getNumThreads()} threads; {_load()}")
    with tempfile.TemporaryDirectory(prefix="bench-tracker-") as tmp:
        folder = Path(tmp)
        for size in ((640, 480), (1280, 720)):
            _speed(folder, size, args.frames, args.repeats)
        if not args.skip_accuracy:
            _accuracy(folder)
    print(_load())
    return 0


if __name__ == "__main__":
    sys.exit(main())
