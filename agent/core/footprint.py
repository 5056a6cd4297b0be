"""Footprints of blocks seen from above: squares at any yaw, their gaps, and the least gap
along a straight slide (separating axes, as sim.scene.separation and the executor judge
contact). Pure numpy, vectorised over many candidate placements at once."""

from __future__ import annotations

import math

import numpy as np


def _lines(a0: np.ndarray, v: np.ndarray, yaw_a, b: np.ndarray, yaw_b, size: float):
    """The separating-axis gap of a square sliding from a0 by t * v (t in [0, 1]) against a
    square at b, as max over the 4 edge normals k of |c_k + m_k t| - r: for squares of one
    size the reach r along each of the four normals is the same, half the edge times
    (1 + |cos d| + |sin d|), d the difference of the yaws. Returns c, m (..., 4) and r (...)."""
    a0, v, b = np.asarray(a0, float), np.asarray(v, float), np.asarray(b, float)
    yaw_a, yaw_b = np.asarray(yaw_a, float), np.asarray(yaw_b, float)
    d = a0 - b
    ca, sa, cb, sb = np.cos(yaw_a), np.sin(yaw_a), np.cos(yaw_b), np.sin(yaw_b)
    dx, dy, vx, vy = d[..., 0], d[..., 1], v[..., 0], v[..., 1]
    c = np.stack(np.broadcast_arrays(dx * ca + dy * sa, -dx * sa + dy * ca, dx * cb + dy * sb, -dx * sb + dy * cb),
                 axis=-1)
    m = np.stack(np.broadcast_arrays(vx * ca + vy * sa, -vx * sa + vy * ca, vx * cb + vy * sb, -vx * sb + vy * cb),
                 axis=-1)
    delta = yaw_a - yaw_b
    r = size / 2 * (1.0 + np.abs(np.cos(delta)) + np.abs(np.sin(delta)))
    return c, m, r


def square_gap(a: np.ndarray, yaw_a, b: np.ndarray, yaw_b, size: float) -> np.ndarray:
    """Separating-axis gap in metres between squares of edge `size` centred at a and b
    (broadcast: a (..., 2), b (..., 2), yaws (...)): > 0 apart, 0 touching, < 0 overlapping;
    a lower bound of the true distance, exact when faces are parallel."""
    c, _, r = _lines(a, np.zeros(2), yaw_a, b, yaw_b, size)
    return np.abs(c).max(axis=-1) - r


def slide_gap(a0: np.ndarray, a1: np.ndarray, yaw_a, b: np.ndarray, yaw_b, size: float) -> np.ndarray:
    """The least separating-axis gap while a square slides in a straight line from a0 to a1
    (not turning) past a square at b: exact, the minimum over the slide of the upper envelope
    of the 8 lines +-(c_k + m_k t), found at the ends or where two lines cross. Broadcast as
    square_gap."""
    a0, a1 = np.asarray(a0, float), np.asarray(a1, float)
    c, m, r = _lines(a0, a1 - a0, yaw_a, b, yaw_b, size)
    c = np.concatenate([c, -c], axis=-1)
    m = np.concatenate([m, -m], axis=-1)
    ci, cj = c[..., :, None], c[..., None, :]
    mi, mj = m[..., :, None], m[..., None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (cj - ci) / (mi - mj)
    t = np.where(np.isfinite(t), np.clip(t, 0.0, 1.0), 0.0).reshape(t.shape[:-2] + (-1,))
    t = np.concatenate([t, np.zeros(t.shape[:-1] + (1,)), np.ones(t.shape[:-1] + (1,))], axis=-1)
    env = (c[..., None, :] + m[..., None, :] * t[..., :, None]).max(axis=-1)
    return env.min(axis=-1) - r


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
