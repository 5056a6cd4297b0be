"""`showme qsr TRAJ.csv`: QSR features per frame and ordered pair of a trajectory, as JSON lines."""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import math
import sys
from collections.abc import Mapping, Sequence
from typing import TextIO

import numpy as np

from agent.cli import UsageError
from agent.core import features as F
from agent.trajectory_io import TrajectoryError, read_trajectory_csv

_LOGGER = logging.getLogger(__name__)

HELP = "print cardir, qdc, QTC_C and mos per frame and ordered pair of a trajectory CSV (frame,object,x,y)"

_QTC = ("qtc_c1", "qtc_c2", "qtc_c3", "qtc_c4")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("traj", metavar="TRAJ.csv", help="CSV with columns frame,object,x,y (z optional)")
    parser.add_argument("--qdc", metavar="LABEL=BOUND,...",
                        help="qdc labels and upper bounds in the CSV's units, QSRLib argd style "
                             "(default adjacent/close/far/very_far at 1.2, 3, 6 block sizes)")
    parser.add_argument("--mos-q", type=float, metavar="Q", help="mos threshold, CSV units (default 0.05 block)")
    parser.add_argument("--qtc-q", type=float, metavar="Q", help="QTC quantisation, CSV units (default 0.02 block)")
    parser.add_argument("--pairs", metavar="A:B,...", help="ordered pairs to report (default all)")
    parser.add_argument("--block-size", type=float, default=0.05,
                        help="edge of one block in CSV units (default 0.05, metres); defaults scale with it")


def run(args: argparse.Namespace) -> int:
    return qsr(args.traj, qdc=args.qdc, mos_q=args.mos_q, qtc_q=args.qtc_q, pairs=args.pairs,
               block_size=args.block_size, out=sys.stdout)


def parse_qdc(text: str) -> dict[str, float]:
    """'adjacent=0.06,close=0.15,far=0.3' -> {label: bound}; UsageError on bad text."""
    out: dict[str, float] = {}
    for item in text.split(","):
        label, sep, bound = item.partition("=")
        label = label.strip()
        if not sep or not label:
            raise UsageError(f"--qdc: expected LABEL=BOUND, got {item!r}")
        if label in out:
            raise UsageError(f"--qdc: label {label!r} given twice")
        try:
            out[label] = float(bound)
        except ValueError:
            raise UsageError(f"--qdc: bound of {label!r} is not a number: {bound!r}") from None
    return out


def parse_pairs(text: str) -> list[tuple[str, str]]:
    """'a:b,b:a' -> [('a', 'b'), ('b', 'a')]; UsageError on bad text."""
    out = []
    for item in text.split(","):
        a, sep, b = item.partition(":")
        if not sep or not a.strip() or not b.strip():
            raise UsageError(f"--pairs: expected A:B, got {item!r}")
        out.append((a.strip(), b.strip()))
    return out


def _positive(value: float | None, option: str) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise UsageError(f"{option} must be > 0, got {value}")


def _qdc_feature(qdc: Mapping[str, float] | None, block_size: float) -> tuple[F.FeatureType, dict]:
    if qdc is None:
        return F.QDC, F.resolve_params(F.QDC, None, block_size)
    if not qdc:
        raise UsageError("--qdc: give at least one LABEL=BOUND")
    # QSRLib argd: labels sorted by bound, the first whose bound >= d wins, and past the
    # last bound comes the last label, so the last label's bound is never used.
    ordered = sorted(qdc.items(), key=lambda kv: kv[1])
    labels = tuple(label for label, _ in ordered)
    feature = dataclasses.replace(F.QDC, alphabet=labels, bias=tuple(1 / (r + 1) for r in range(len(labels))))
    try:
        return feature, F.resolve_params(feature, {"bounds": [b for _, b in ordered[:-1]]}, 1.0)
    except F.FeatureError as err:
        raise UsageError(f"--qdc: {err}") from None


def qsr(
    path: str,
    qdc: str | Mapping[str, float] | None = None,
    mos_q: float | None = None,
    qtc_q: float | None = None,
    pairs: str | Sequence[tuple[str, str]] | None = None,
    block_size: float = 0.05,
    out: TextIO | None = None,
) -> int:
    """Write one JSON line per frame and ordered pair (a, b) to `out`:
    {"frame", "a", "b", "cardir", "qdc", "qtc_c": "C1,C2,C3,C4", "mos_a", "mos_b"},
    null where undefined (mos and QTC on the first frame). Thresholds are in the CSV's units."""
    out = sys.stdout if out is None else out
    if not (math.isfinite(block_size) and block_size > 0):
        raise UsageError(f"--block-size must be > 0, got {block_size}")
    _positive(mos_q, "--mos-q")
    _positive(qtc_q, "--qtc-q")
    qdc = parse_qdc(qdc) if isinstance(qdc, str) else qdc
    pairs = parse_pairs(pairs) if isinstance(pairs, str) else pairs
    qdc_type, qdc_params = _qdc_feature(qdc, block_size)
    try:
        frames, objects, pos = read_trajectory_csv(path)
    except TrajectoryError as err:
        raise UsageError(str(err)) from None
    if pairs is None:
        pairs = [(a, b) for a in objects for b in objects if a != b]
    index = {obj: i for i, obj in enumerate(objects)}
    for a, b in pairs:
        for obj in (a, b):
            if obj not in index:
                raise UsageError(f"--pairs: no object {obj!r} in {path}; it has {', '.join(objects)}")
        if a == b:
            raise UsageError(f"--pairs: {a}:{b} pairs an object with itself")

    track = F.Track(pos)
    mos_q = F.resolve_params(F.MOS, None, block_size)["q"] if mos_q is None else mos_q
    qtc_q = F.resolve_params(F.QTC_C1, None, block_size)["q"] if qtc_q is None else qtc_q
    # All thresholds are in CSV units by now: compute with block_size 1.
    cardir = F.compute("cardir", track)
    qdc_codes = F.compute(qdc_type, track, qdc_params)
    mos = F.compute("mos", track, {"q": mos_q})
    qtc = F.compute_all(track, {name: {"q": qtc_q} for name in _QTC}, names=_QTC)
    qtc_codes = np.stack([qtc[name] for name in _QTC], axis=-1)

    def label(alphabet: tuple[str, ...], code: int) -> str | None:
        return None if code == F.UNDEFINED else alphabet[code]

    qtc_alphabet = F.QTC_C1.alphabet
    for t, frame in enumerate(frames.tolist()):
        for a, b in pairs:
            i, j = index[a], index[b]
            c = qtc_codes[t, i, j]
            record = {
                "frame": frame,
                "a": a,
                "b": b,
                "cardir": label(F.CARDIR.alphabet, cardir[t, i, j]),
                "qdc": label(qdc_type.alphabet, qdc_codes[t, i, j]),
                "qtc_c": None if c[0] == F.UNDEFINED else ",".join(qtc_alphabet[v] for v in c),
                "mos_a": label(F.MOS.alphabet, mos[t, i]),
                "mos_b": label(F.MOS.alphabet, mos[t, j]),
            }
            out.write(json.dumps(record) + "\n")
    return 0
