"""Oriented-square footprints: gaps as the scene and the executor judge them, exact along a slide."""

from __future__ import annotations

import math

import numpy as np

from agent.core.footprint import slide_gap, square_gap, squared_with, turn_gap
from sim.scene import Block, separation


def test_footprint_square_gap_is_the_scene_separation_at_any_yaw():
    rng = np.random.default_rng(0)
    for _ in range(300):
        a, b = rng.uniform(-0.15, 0.15, 2), rng.uniform(-0.15, 0.15, 2)
        ya, yb = rng.uniform(-math.pi, math.pi, 2)
        want = separation(Block("a", "red", 0.05, tuple(a), ya), Block("b", "red", 0.05, tuple(b), yb))
        assert abs(float(square_gap(a, ya, b, yb, 0.05)) - want) < 1e-12


def test_footprint_turned_squares_can_stand_side_by_side():
    # a square turned by 30 degrees against another: face to face their centres are
    # 0.5 + 0.5 * (cos 30 + sin 30) = 1.18 blocks apart, nearer than a diagonal (1.41)
    yaw = math.radians(30)
    d = 0.5 + 0.5 * (math.cos(yaw) + math.sin(yaw))
    assert d < 1.2
    assert abs(float(square_gap(np.array([d * 0.05, 0.0]), yaw, np.zeros(2), 0.0, 0.05))) < 1e-12
    assert float(square_gap(np.array([(d - 0.01) * 0.05, 0.0]), yaw, np.zeros(2), 0.0, 0.05)) < 0


def test_footprint_slide_gap_is_the_least_gap_over_the_slide():
    rng = np.random.default_rng(1)
    ts = np.linspace(0.0, 1.0, 4001)
    for _ in range(200):
        a0, a1 = rng.uniform(-0.2, 0.2, 2), rng.uniform(-0.2, 0.2, 2)
        b = rng.uniform(-0.05, 0.05, 2)
        ya, yb = rng.uniform(-1, 1, 2)
        dense = square_gap(a0[None] + ts[:, None] * (a1 - a0)[None], ya, b, yb, 0.05).min()
        exact = float(slide_gap(a0, a1, ya, b, yb, 0.05))
        # never above what dense sampling finds, and below it only by what lies between samples
        assert dense - 1e-4 <= exact <= dense + 1e-12
    # vectorised over candidates and blocks at once
    out = slide_gap(rng.uniform(size=(7, 1, 2)), rng.uniform(size=(7, 1, 2)), rng.uniform(size=(7, 1)),
                    rng.uniform(size=(1, 3, 2)), rng.uniform(size=(1, 3)), 0.05)
    assert out.shape == (7, 3)


def test_footprint_turning_in_place_sweeps_the_corners():
    # squares side by side, touching: turning one in place would push its corners into the other
    a, b = np.array([0.05, 0.0]), np.zeros(2)
    assert abs(float(square_gap(a, 0.0, b, 0.0, 0.05))) < 1e-12
    assert float(turn_gap(a, 0.0, 0.4, b, 0.0, 0.05)) < 0
    assert float(turn_gap(a + [0.05, 0.0], 0.0, 0.4, b, 0.0, 0.05)) > 0
    assert abs(math.remainder(squared_with(0.1, 0.5 + math.pi / 2) - 0.5, math.pi / 2)) < 1e-12
