"""Footprints of blocks seen from above: squares at any yaw, their gaps, and the least gap
along a straight slide (separating axes, as sim.scene.separation and the executor judge
contact). Pure numpy, vectorised over many candidate placements at once."""

from __future__ import annotations

import math

import numpy as np


def _axes(yaw: np.ndarray) -> np.ndarray:
    """The two edge normals of squares at `yaw`: shape yaw.shape + (2, 2)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([np.stack([c, s], axis=-1), np.stack([-s, c], axis=-1)], axis=-2)


def _radius(yaw: np.ndarray, axes: np.ndarray, half: float) -> np.ndarray:
    """Half-extent along each axis (..., k, 2) of squares of half edge `half` at yaw (...)."""
    own = _axes(yaw)  # (..., 2, 2)
    proj = np.abs(np.einsum("...kd,...jd->...kj", axes, own))  # (..., k, 2)
    return half * proj.sum(axis=-1)


def _lines(a0: np.ndarray, v: np.ndarray, yaw_a: np.ndarray, b: np.ndarray, yaw_b: np.ndarray,
           size: float) -> tuple[np.ndarray, np.ndarray]:
    """Gap along each of the 4 separating axes as lines g(t) = c + m t for a square sliding
    from a0 by t * v (t in [0, 1]) against a square at b: as |x| is max(x, -x), 8 lines whose
    upper envelope is the separating-axis gap. Shapes (..., 8)."""
    a0, v, b = np.asarray(a0, float), np.asarray(v, float), np.asarray(b, float)
    yaw_a, yaw_b = np.asarray(yaw_a, float), np.asarray(yaw_b, float)
    shape = np.broadcast_shapes(a0.shape[:-1], v.shape[:-1], b.shape[:-1], yaw_a.shape, yaw_b.shape)
    a0, v, b = (np.broadcast_to(x, shape + (2,)) for x in (a0, v, b))
    yaw_a, yaw_b = np.broadcast_to(yaw_a, shape), np.broadcast_to(yaw_b, shape)
    axes = np.concatenate([_axes(yaw_a), _axes(yaw_b)], axis=-2)  # (..., 4, 2)
    r = _radius(yaw_a, axes, size / 2) + _radius(yaw_b, axes, size / 2)
    c = np.einsum("...kd,...d->...k", axes, a0 - b)
    m = np.einsum("...kd,...d->...k", axes, v)
    return np.concatenate([c - r, -c - r], axis=-1), np.concatenate([m, -m], axis=-1)


def square_gap(a: np.ndarray, yaw_a, b: np.ndarray, yaw_b, size: float) -> np.ndarray:
    """Separating-axis gap in metres between squares of edge `size` centred at a and b
    (broadcast: a (..., 2), b (..., 2), yaws (...)): > 0 apart, 0 touching, < 0 overlapping;
    a lower bound of the true distance, exact when faces are parallel."""
    c, _ = _lines(a, np.zeros(2), yaw_a, b, yaw_b, size)
    return c.max(axis=-1)


def slide_gap(a0: np.ndarray, a1: np.ndarray, yaw_a, b: np.ndarray, yaw_b, size: float) -> np.ndarray:
    """The least separating-axis gap while a square slides in a straight line from a0 to a1
    (not turning) past a square at b: exact, the minimum over the slide of the upper envelope
    of 8 lines, found at the ends or where two lines cross. Broadcast as square_gap."""
    a0, a1 = np.asarray(a0, float), np.asarray(a1, float)
    c, m = _lines(a0, a1 - a0, yaw_a, b, yaw_b, size)
    ci, cj = c[..., :, None], c[..., None, :]
    mi, mj = m[..., :, None], m[..., None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (cj - ci) / (mi - mj)
    t = np.where(np.isfinite(t), np.clip(t, 0.0, 1.0), 0.0).reshape(t.shape[:-2] + (-1,))
    t = np.concatenate([t, np.zeros(t.shape[:-1] + (1,)), np.ones(t.shape[:-1] + (1,))], axis=-1)
    env = (c[..., None, :] + m[..., None, :] * t[..., :, None]).max(axis=-1)
    return env.min(axis=-1)


def turn_gap(a: np.ndarray, yaw0, yaw1, b: np.ndarray, yaw_b, size: float, n: int = 9) -> np.ndarray:
    """The least gap while a square at a turns in place from yaw0 to yaw1 beside a square at
    b (sampled at n yaws; a turn of a quarter turn or less sweeps little between samples)."""
    yaw0, yaw1 = np.asarray(yaw0, float), np.asarray(yaw1, float)
    out = None
    for f in np.linspace(0.0, 1.0, n):
        g = square_gap(a, yaw0 + f * (yaw1 - yaw0), b, yaw_b, size)
        out = g if out is None else np.minimum(out, g)
    return out


def squared_with(yaw: float, other: float) -> float:
    """The yaw nearest `yaw` at which a square is squared up with one at `other` (their sides
    parallel): other's yaw plus the whole quarter turns that come nearest."""
    period = math.pi / 2
    return yaw + math.remainder(other - yaw, period)
