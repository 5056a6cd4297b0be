"""Throughput of agent.core.features.compute_all vs the QSRLib transcription (tests/qsrlib_reference.py).

Run: .venv/bin/python bench/qsr_throughput.py [--repeats 5]
Prints frames/s for 2 and 10 objects x 1,000 frames (all feature types), best of the repeats,
and the same for QSRLib's per-frame functions on the same inputs (mos, cardir, argd, QTC_C,
move_dir; fewer frames for the slow case, the rate is per frame), then the ratio.
Targets: >= 100x QSRLib's published-scale ~6,100 frames/s (2 objects) and ~148 frames/s (10 objects).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import qsrlib_reference as ref  # noqa: E402

from agent.core import features as F  # noqa: E402

BLOCK = 0.05


def _track(n_objects: int, n_frames: int, seed: int = 0) -> F.Track:
    rng = np.random.default_rng(seed)
    pos = np.cumsum(rng.normal(scale=0.01, size=(n_frames, n_objects, 2)), axis=0)
    yaw = np.cumsum(rng.normal(scale=0.05, size=(n_frames, n_objects)), axis=0)
    return F.Track(pos, yaw)


def _best(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _qsrlib_all(pos: np.ndarray) -> None:
    q_mos = F.MOS.defaults["q"] * BLOCK
    q_qtc = F.QTC_C1.defaults["q"] * BLOCK
    bounds = [b * BLOCK for b in F.QDC.defaults["bounds"]]
    ref.mos_frames(pos, q_mos)
    ref.cardir_frames(pos)
    ref.argd_frames(pos, dict(zip(F.QDC.alphabet, bounds + [bounds[-1] * 2])))
    ref.qtc_c_frames(pos, q_qtc)
    ref.move_dir_frames(pos, q_mos)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(f"numpy {np.__version__}; all {len(F.FEATURES)} feature types via compute_all; best of {args.repeats}")
    for n_objects, ref_frames in ((2, 1000), (10, 100)):
        track = _track(n_objects, 1000)
        ours = _best(lambda: F.compute_all(track, block_size=BLOCK), args.repeats)
        ours_fps = 1000 / ours
        small = track.pos[:ref_frames]
        theirs = _best(lambda: _qsrlib_all(small), max(1, min(args.repeats, 2)))
        theirs_fps = ref_frames / theirs
        print(f"{n_objects:2d} objects x 1000 frames: showme {ours_fps:12,.0f} frames/s ({ours * 1e3:7.2f} ms); "
              f"QSRLib transcription {theirs_fps:9,.0f} frames/s (on {ref_frames} frames); "
              f"ratio {ours_fps / theirs_fps:7.0f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
