"""Implication between patterns over different feature types, computed on a corpus.

Within one feature and binding, scoring.truth_table decides implication exactly. Across
feature types the link runs through geometry (a block that is stationary has no
direction of motion and does not approach anything), so it is decided on a corpus of
small generated situations: p1 implies p2 when p2 holds on every situation where p1
holds (and p1 holds somewhere). The corpus mixes still objects, moves just under and
just over every threshold, straight slides, circles and random steps, so that a
geometric dependence shows and a coincidence does not.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import Any

import numpy as np

from agent.core import features as F
from agent.core.concepts import VALUE_TEMPLATES, Pattern

N_SEQUENCES = 6000
MAX_FRAMES = 5
N_STACKED = 3000
"""Further situations with heights (one block lifted onto, next to or off the other), used
only when a pattern is about heights (FeatureType.needs_z): the plane-only implications
are decided on the first N_SEQUENCES alone, as before heights existed."""


def _json_key(params: Mapping[str, Mapping[str, Any]]) -> tuple:
    return tuple(sorted((k, tuple(sorted((kk, str(vv)) for kk, vv in v.items()))) for k, v in params.items()))


def _corpus_positions(rng: np.random.Generator, n: int, n_frames: int, thresholds: tuple[float, ...]) -> np.ndarray:
    """Positions (n, n_frames, 2 objects, 2) in block sizes."""
    pos = np.zeros((n, n_frames, 2, 2))
    pos[:, 0, 0] = rng.uniform(-8, 8, (n, 2))
    pos[:, 0, 1] = rng.uniform(-8, 8, (n, 2))
    scales = np.array([0.0, 0.5, 1.0, 3.0])
    th = np.array(thresholds)
    for obj in range(2):
        kind = rng.integers(0, 5, n)  # 0 still, 1 near-threshold jitter, 2 straight, 3 circle, 4 random
        step_len = rng.choice(scales, n) * rng.uniform(0.5, 1.5, n)
        near = rng.choice(th, n) * rng.choice([0.9, 0.999, 1.001, 1.1], n)
        heading = rng.uniform(-np.pi, np.pi, n)
        turn = rng.choice([-1.0, 1.0], n) * rng.uniform(0.1, 0.8, n)
        for f in range(1, n_frames):
            prev = pos[:, f - 1, obj]
            rnd = rng.uniform(-np.pi, np.pi, n)
            h = np.where(kind == 3, heading + turn * f, np.where(kind == 4, rnd, heading))
            length = np.where(kind == 0, 0.0, np.where(kind == 1, near, step_len))
            length = np.where(kind == 4, rng.uniform(0, 2, n) * rng.choice([0, 1], n), length)
            pos[:, f, obj] = prev + length[:, None] * np.stack([np.cos(h), np.sin(h)], axis=1)
    return pos


@functools.lru_cache(maxsize=4)
def _corpus(params_key: tuple, seed: int = 7) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Feature codes over the corpus: name -> (n_seq, n_frames, ...) and lengths (n_seq,)."""
    params = {k: dict((kk, _parse(vv)) for kk, vv in v) for k, v in params_key}
    rng = np.random.default_rng(seed)
    thresholds = tuple(sorted({float(F.resolve_params(F.FEATURES[n], params.get(n), 1.0)[k])
                               for n in F.FEATURES.names() for k in ("q",)
                               if "q" in F.FEATURES[n].defaults}))
    n_frames = MAX_FRAMES
    pos = _corpus_positions(rng, N_SEQUENCES, n_frames, thresholds or (0.25,))
    turns = rng.choice([0.0, 0.0, 0.03, 0.1, -0.1], (N_SEQUENCES, n_frames, 2))
    # a block that stays put stays as it was, turned neither way: a person who turns a block
    # has moved it (so "the green block is always stationary" covers how it is turned)
    step = np.concatenate([np.zeros((N_SEQUENCES, 1, 2)), np.linalg.norm(np.diff(pos, axis=1), axis=3)], axis=1)
    turns[step <= min(thresholds or (0.25,))] = 0.0
    yaw = np.cumsum(turns, axis=1)
    lengths = rng.integers(2, n_frames + 1, N_SEQUENCES)
    # situations with heights, from their own generator (the plane-only corpus stays as it was)
    zrng = np.random.default_rng(seed + 1)
    zpos = _corpus_positions(zrng, N_STACKED, n_frames, thresholds or (0.25,))
    z = np.zeros((N_STACKED, n_frames, 2))
    upper = zrng.integers(0, 2, N_STACKED)  # the block that gets lifted
    rows = np.arange(N_STACKED)
    for f in range(n_frames):
        over = zrng.random(N_STACKED) < 0.6
        lift = zrng.choice([0.0, 0.4, 0.6, 1.0, 1.0, 1.4, 1.6, 2.5], N_STACKED)
        z[rows, f, upper] = np.where(zrng.random(N_STACKED) < 0.8, lift, 0.0)
        off = zrng.uniform(-0.7, 0.7, (N_STACKED, 2))
        zpos[rows, f, upper] = np.where(over[:, None], zpos[rows, f, 1 - upper] + off, zpos[rows, f, upper])
    pos = np.concatenate([pos, zpos])
    yaw = np.concatenate([yaw, np.zeros((N_STACKED, n_frames, 2))])
    heights = np.concatenate([np.zeros((N_SEQUENCES, n_frames, 2)), z])
    lengths = np.concatenate([lengths, zrng.integers(2, n_frames + 1, N_STACKED)])
    n_seq = N_SEQUENCES + N_STACKED
    flat = F.Track(pos=pos.reshape(-1, 2, 2), yaw=yaw.reshape(-1, 2), z=heights.reshape(-1, 2))
    codes = F.compute_all(flat, params, block_size=1.0)
    out = {}
    for name, c in codes.items():
        c = c.reshape((n_seq, n_frames) + c.shape[1:]).copy()
        if F.FEATURES[name].undefined_first:
            c[:, 0] = F.UNDEFINED  # the flattening joined unrelated sequences
        out[name] = c
    return out, lengths


def _parse(v: str):
    try:
        return float(v)
    except ValueError:
        return tuple(float(x) for x in v.strip("()[] ").split(",") if x.strip())


def _series(codes: dict[str, np.ndarray], p: Pattern, index: Mapping[str, int]) -> np.ndarray:
    c = codes[p.feature]
    if F.FEATURES[p.feature].arity == 1:
        return c[:, :, index[p.roles[0]]]
    return c[:, :, index[p.roles[0]], index[p.roles[1]]]


def _truth(p: Pattern, s: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Strict truth of p on each corpus sequence (every frame, not a fraction)."""
    from agent.core.patterns import compare, domain_of

    n, L = s.shape
    frame = np.arange(L)[None, :]
    valid = (frame < lengths[:, None]) & (s != F.UNDEFINED)
    first_idx = np.argmax(valid, axis=1)
    last_idx = L - 1 - np.argmax(valid[:, ::-1], axis=1)
    rows = np.arange(n)
    first, last = s[rows, first_idx], s[rows, last_idx]
    has = valid.any(axis=1)
    feature = F.FEATURES[p.feature]
    if p.template in VALUE_TEMPLATES:
        dom = np.zeros(len(feature.alphabet) + 1, dtype=bool)
        dom[list(domain_of(feature, p.op, p.value))] = True
        if p.template == "initial":
            return has & dom[first]
        if p.template == "final":
            return has & dom[last]
        return has & np.where(valid, dom[np.where(valid, s, 0)], True).all(axis=1)
    if p.template == "start_end":
        return has & compare(p.op, first, last)
    pair_valid = valid[:, :-1] & valid[:, 1:]
    ok = np.where(pair_valid, compare(p.op, s[:, :-1], s[:, 1:]), True)
    return has & ok.all(axis=1)


@functools.lru_cache(maxsize=200_000)
def _cached_truth(p: Pattern, roles: tuple[str, ...], params_key: tuple) -> np.ndarray:
    codes, lengths = _corpus(params_key)
    index = {r: i for i, r in enumerate(roles)}
    return _truth(p, _series(codes, p, index), lengths)


def corpus_implies(p1: Pattern, p2: Pattern, params: Mapping[str, Mapping[str, Any]]) -> bool:
    """Whether p1 implies p2 on the generated corpus (both about at most two roles)."""
    roles = tuple(sorted(set(p1.roles) | set(p2.roles)))
    if len(roles) > 2:
        return False
    if len(roles) == 1:
        roles = roles + ("_other",)
    key = _json_key(params)
    heights = F.FEATURES[p1.feature].needs_z or F.FEATURES[p2.feature].needs_z
    n = None if heights else N_SEQUENCES
    t1 = _cached_truth(p1, roles, key)[:n]
    if not t1.any():
        return False
    t2 = _cached_truth(p2, roles, key)[:n]
    return bool(np.all(~t1 | t2))
