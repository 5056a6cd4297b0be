"""`showme qsr TRAJ.csv`: QSR features per frame and ordered pair of a trajectory, as JSON lines or CSV.

Values are QSRLib's (docs/features.md, docs/qsrlib.md): cardir, qdc (QSRLib's argd, on 3-D positions
when the file has a z column), QTC_C and mos, with QSRLib's quantisation factor 0 allowed. The whole
trajectory is computed at once and written column by column (each column's few texts made once, then
taken and joined by pyarrow's kernels), so the output keeps up with the computation.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json
import logging
import math
import sys
from collections.abc import Mapping, Sequence
from typing import IO, Any

import numpy as np

from agent.cli import UsageError
from agent.core import features as F
from agent.qsrlib import argd_codes
from agent.trajectory_io import TrajectoryError, read_trajectory_csv_fast, read_trajectory_csv_z

_LOGGER = logging.getLogger(__name__)

HELP = "print cardir, qdc, QTC_C and mos per frame and ordered pair of a trajectory CSV (frame,object,x,y[,z])"

FORMATS = ("jsonl", "csv")
"""Output formats: one JSON object a line (the default), or CSV with a header and one column per QTC component."""

BLOCK_FRAMES = 20000
"""Frames written at a time (bounds the memory of the text being made)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("traj", metavar="TRAJ.csv", help="CSV with columns frame,object,x,y (z optional)")
    parser.add_argument("--qdc", metavar="LABEL=BOUND,...",
                        help="qdc labels and upper bounds in the CSV's units, QSRLib argd style "
                             "(default adjacent/close/far/very_far at 1.2, 3, 6 block sizes)")
    parser.add_argument("--mos-q", type=float, metavar="Q",
                        help="mos threshold, CSV units, >= 0 (QSRLib's default is 0; ours 0.05 block)")
    parser.add_argument("--qtc-q", type=float, metavar="Q",
                        help="QTC quantisation, CSV units, >= 0 (QSRLib's default is 0; ours 0.02 block)")
    parser.add_argument("--pairs", metavar="A:B,...", help="ordered pairs to report (default all)")
    parser.add_argument("--block-size", type=float, default=0.05,
                        help="edge of one block in CSV units (default 0.05, metres); defaults scale with it")
    parser.add_argument("--format", choices=FORMATS, default="jsonl",
                        help="jsonl: one JSON object a line (default); csv: a header and one row a frame and pair")


def run(args: argparse.Namespace) -> int:
    return qsr(args.traj, qdc=args.qdc, mos_q=args.mos_q, qtc_q=args.qtc_q, pairs=args.pairs,
               block_size=args.block_size, out=sys.stdout, fmt=args.format)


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


def _quantisation(value: float | None, option: str) -> None:
    if value is not None and not (math.isfinite(value) and value >= 0):
        raise UsageError(f"{option} must be >= 0, got {value}")


def _qdc_labels(qdc: Mapping[str, float] | None, block_size: float) -> tuple[tuple[str, ...], list[float]]:
    """qdc's labels and their thresholds in CSV units, sorted: QSRLib argd, the first label whose bound
    is >= the distance wins, and past the last bound the last label (so its bound is never used)."""
    if qdc is None:
        bounds = F.resolve_params(F.QDC, None, block_size)["bounds"]
        return F.QDC.alphabet, [*bounds, math.inf]
    if not qdc:
        raise UsageError("--qdc: give at least one LABEL=BOUND")
    ordered = sorted(qdc.items(), key=lambda kv: kv[1])
    try:  # the learner's check of bounds: finite, >= 0, strictly increasing
        feature = dataclasses.replace(F.QDC, alphabet=tuple(k for k, _ in ordered),
                                      bias=tuple(1 / (r + 1) for r in range(len(ordered))))
        F.resolve_params(feature, {"bounds": [b for _, b in ordered[:-1]]}, 1.0)
    except F.FeatureError as err:
        raise UsageError(f"--qdc: {err}") from None
    return tuple(k for k, _ in ordered), [b for _, b in ordered]


def qsr(
    path: str,
    qdc: str | Mapping[str, float] | None = None,
    mos_q: float | None = None,
    qtc_q: float | None = None,
    pairs: str | Sequence[tuple[str, str]] | None = None,
    block_size: float = 0.05,
    out: IO[str] | None = None,
    fmt: str = "jsonl",
) -> int:
    """Write one record per frame and ordered pair (a, b) to `out`: JSON lines
    {"frame", "a", "b", "cardir", "qdc", "qtc_c": "C1,C2,C3,C4", "mos_a", "mos_b"} (null where
    undefined: mos and QTC on the first frame), or CSV frame,a,b,cardir,qdc,qtc_c1..qtc_c4,mos_a,mos_b
    (empty where undefined). Thresholds are in the CSV's units; 0 is allowed for mos and QTC, as in
    QSRLib, and then any floating-point jitter counts as motion."""
    out = sys.stdout if out is None else out
    if fmt not in FORMATS:
        raise UsageError(f"--format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    if not (math.isfinite(block_size) and block_size > 0):
        raise UsageError(f"--block-size must be > 0, got {block_size}")
    _quantisation(mos_q, "--mos-q")
    _quantisation(qtc_q, "--qtc-q")
    qdc = parse_qdc(qdc) if isinstance(qdc, str) else qdc
    pairs = parse_pairs(pairs) if isinstance(pairs, str) else pairs
    labels, thresholds = _qdc_labels(qdc, block_size)
    try:
        frames, objects, pos, z = read_trajectory_csv_fast(path) or read_trajectory_csv_z(path)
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
    ii = np.array([index[a] for a, _ in pairs], dtype=np.intp)
    jj = np.array([index[b] for _, b in pairs], dtype=np.intp)
    # Every code as 0..k with 0 = undefined, per frame and pair: shape (n_frames, n_pairs).
    cardir = F.FEATURES["cardir"].compute(track, {})[:, ii, jj].astype(np.int64) + 1
    qdc_codes = argd_codes(pos, z, thresholds)[:, ii, jj].astype(np.int64) + 1
    mos = F.MOS.compute(track, {"q": float(mos_q)}).astype(np.int64) + 1
    qtc = F.qtc_c(track, float(qtc_q))[:, ii, jj].astype(np.int64)
    qtc_code = np.where(qtc[..., 0] == F.UNDEFINED, 0, 1 + ((qtc[..., 0] * 3 + qtc[..., 1]) * 3 + qtc[..., 2]) * 3 + qtc[..., 3])
    codes = (np.broadcast_to(np.arange(len(pairs)), cardir.shape), cardir, qdc_codes, qtc_code, mos[:, ii], mos[:, jj])
    writer = _Writer(fmt, pairs, labels)
    target = getattr(out, "buffer", None)
    if target is not None:
        out.flush()
    if fmt == "csv":
        _put(out, target, ("frame,a,b,cardir,qdc,qtc_c1,qtc_c2,qtc_c3,qtc_c4,mos_a,mos_b\n").encode())
    for start in range(0, len(frames), BLOCK_FRAMES):
        stop = min(start + BLOCK_FRAMES, len(frames))
        _put(out, target, writer.text(frames[start:stop], [c[start:stop] for c in codes]))
    if target is not None:
        target.flush()
    return 0


def _put(out: IO[str], target: Any, data: bytes) -> None:
    if target is not None:
        target.write(data)
    else:
        out.write(data.decode("utf-8"))


class _Writer:
    """The text of records from their codes, column by column: each column's few possible texts are
    made once (a pair's names, "cardir": "e"...), and pyarrow's kernels take and join them."""

    def __init__(self, fmt: str, pairs: Sequence[tuple[str, str]], labels: Sequence[str]) -> None:
        import pyarrow as pa

        self.fmt = fmt
        mos = [None, *F.MOS.alphabet]
        qtc = [None] + [[F.QTC_C1.alphabet[(k // 3 ** (3 - i)) % 3] for i in range(4)] for k in range(81)]
        columns = ([(a, b) for a, b in pairs], [None, *F.CARDIR.alphabet], [None, *labels], qtc, mos, mos)
        if fmt == "jsonl":  # exactly what json.dumps writes for the record
            texts = [[f", {json.dumps({'a': a, 'b': b})[1:-1]}" for a, b in columns[0]],
                     [f', "cardir": {json.dumps(v)}' for v in columns[1]],
                     [f', "qdc": {json.dumps(v)}' for v in columns[2]],
                     [f', "qtc_c": {json.dumps(None if v is None else ",".join(v))}' for v in columns[3]],
                     [f', "mos_a": {json.dumps(v)}' for v in columns[4]],
                     [f', "mos_b": {json.dumps(v)}}}\n' for v in columns[5]]]
            self.head = '{"frame": '
        else:
            texts = [["," + _csv_row([a, b]) for a, b in columns[0]],
                     ["," + (v or "") for v in columns[1]], ["," + _csv_row([v or ""]) for v in columns[2]],
                     ["," + ",".join(v or [""] * 4) for v in columns[3]],
                     ["," + (v or "") for v in columns[4]], ["," + (v or "") + "\n" for v in columns[5]]]
            self.head = ""
        self.columns = [pa.array(t, type=pa.large_string()) for t in texts]

    def text(self, frames: np.ndarray, codes: Sequence[np.ndarray]) -> bytes:
        """The records of frames (n,) with each column's codes (n, n_pairs), frame by frame, pair by pair."""
        import pyarrow as pa
        import pyarrow.compute as pc

        n_pairs = codes[0].shape[1]
        parts = [column.take(pa.array(np.ascontiguousarray(c).reshape(-1))) for column, c in zip(self.columns, codes)]
        frame_text = pc.cast(pa.array(np.repeat(frames, n_pairs)), pa.large_string())
        lines = pc.binary_join_element_wise(pa.scalar(self.head, pa.large_string()), frame_text, *parts,
                                            pa.scalar("", pa.large_string()))
        offsets = np.frombuffer(lines.buffers()[1], dtype=np.int64)[lines.offset:lines.offset + len(lines) + 1]
        return lines.buffers()[2].to_pybytes()[offsets[0]:offsets[-1]]


def _csv_row(values: Sequence[str]) -> str:
    """Values as one CSV row without its line end (quoted where a value needs it)."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="").writerow(values)
    return buf.getvalue()
