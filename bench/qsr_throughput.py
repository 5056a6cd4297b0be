"""Throughput of showme's QSRs against the QSRLib transcription (tests/qsrlib_reference.py), in one run:
in process (agent.core.features.compute_all) and end to end through the CLI (`showme qsr`: a fresh
process that reads the CSV, computes and writes every record).

Run: .venv/bin/python bench/qsr_throughput.py [--repeats 3] [--frames-2 100000] [--frames-10 10000]

For 2 and 10 objects (90 ordered pairs) it prints frames per second:
- in process: all feature types via compute_all, best of the repeats, against QSRLib's per-frame
  functions for mos, cardir, argd, QTC_C and move_dir on the same positions;
- end to end: `showme qsr FILE` (JSON lines) and `showme qsr FILE --format csv`, wall clock of the
  whole process with its output going to a file, best of the repeats, against QSRLib's functions for
  what the command reports (cardir, argd, QTC_C, mos), measured on a prefix of the same positions
  (QSRLib costs the same per frame, so its rate on fewer frames stands for the whole file).
Targets: in process over 100x QSRLib; end to end at least 30x for both sizes. The machine's load
average is printed beside the figures: compare ratios from one run.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

import qsrlib_reference as ref  # noqa: E402

from agent.core import features as F  # noqa: E402
from agent.trajectory_io import write_trajectory_csv  # noqa: E402

BLOCK = 0.05
SHOWME = Path(sys.executable).with_name("showme")


def _positions(n_objects: int, n_frames: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.normal(scale=0.01, size=(n_frames, n_objects, 2)), axis=0)


def _best(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _qsrlib(pos: np.ndarray, *, move_dir: bool) -> None:
    """QSRLib's per-frame functions with showme's default parameters (in CSV units)."""
    q_mos = F.MOS.defaults["q"] * BLOCK
    q_qtc = F.QTC_C1.defaults["q"] * BLOCK
    bounds = [b * BLOCK for b in F.QDC.defaults["bounds"]]
    ref.mos_frames(pos, q_mos)
    ref.cardir_frames(pos)
    ref.argd_frames(pos, dict(zip(F.QDC.alphabet, bounds + [bounds[-1] * 2])))
    ref.qtc_c_frames(pos, q_qtc)
    if move_dir:
        ref.move_dir_frames(pos, q_mos)


def _cli(path: Path, out: Path, *extra: str) -> None:
    with open(out, "wb") as sink:
        done = subprocess.run([str(SHOWME), "qsr", str(path), *extra], stdout=sink, stderr=subprocess.PIPE)
    if done.returncode != 0:
        raise RuntimeError(f"showme qsr failed: {done.stderr.decode()[-500:]}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--frames-2", type=int, default=100_000, help="frames of the 2-object file (default %(default)s)")
    parser.add_argument("--frames-10", type=int, default=10_000, help="frames of the 10-object file (default %(default)s)")
    args = parser.parse_args()
    print(f"numpy {np.__version__}; load average {' '.join(f'{v:.1f}' for v in os.getloadavg())}; best of {args.repeats}")
    with tempfile.TemporaryDirectory() as tmp:
        for n_objects, n_frames, ref_in, ref_cli in ((2, args.frames_2, 1000, 2000), (10, args.frames_10, 100, 100)):
            pos = _positions(n_objects, n_frames)
            track = F.Track(pos[:1000])
            ours = 1000 / _best(lambda: F.compute_all(track, block_size=BLOCK), args.repeats)
            theirs = ref_in / _best(lambda: _qsrlib(pos[:ref_in], move_dir=True), max(1, min(args.repeats, 2)))
            print(f"{n_objects:2d} objects, in process (all feature types): showme {ours:12,.0f} frames/s; "
                  f"QSRLib transcription {theirs:9,.0f} frames/s; ratio {ours / theirs:6.0f}x")
            path = Path(tmp) / f"traj{n_objects}.csv"
            write_trajectory_csv(path, range(n_frames), [f"o{i}" for i in range(n_objects)], pos)
            theirs = ref_cli / _best(lambda: _qsrlib(pos[:ref_cli], move_dir=False), max(1, min(args.repeats, 2)))
            n_pairs = n_objects * (n_objects - 1)
            for label, extra in (("JSON lines", ()), ("--format csv", ("--format", "csv"))):
                wall = _best(lambda: _cli(path, Path(tmp) / "out.txt", *extra), args.repeats)
                cli = n_frames / wall
                print(f"{n_objects:2d} objects, end to end `showme qsr` {label:12s} ({n_frames:,} frames, "
                      f"{n_frames * n_pairs:,} records, {wall:5.2f} s): {cli:10,.0f} frames/s; "
                      f"QSRLib transcription (cardir, argd, QTC_C, mos) {theirs:9,.0f} frames/s; ratio {cli / theirs:5.1f}x")
    print(f"load average after: {' '.join(f'{v:.1f}' for v in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
