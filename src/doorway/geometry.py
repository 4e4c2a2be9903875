"""Plain numpy geometry: distances between points, segments and discs.

This module is the verifier's and the initial guess's geometry. The planner's symbolic
(CasADi) clearance lives in :mod:`doorway.planning.terms.equations`; the two are written
separately on purpose so that the verifier does not share the planner's code path.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

Point = tuple[float, float]


def point_segment_distance(p: Sequence[float], a: Sequence[float], b: Sequence[float]) -> float:
    """Euclidean distance from point ``p`` to the closed segment ``[a, b]`` [m]."""
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    wx, wy = p[0] - ax, p[1] - ay
    den = dx * dx + dy * dy
    t = 0.0 if den == 0.0 else min(1.0, max(0.0, (wx * dx + wy * dy) / den))
    return math.hypot(wx - t * dx, wy - t * dy)


def points_segments_distance(p: ArrayLike, a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Vectorised point-to-segment distance; ``p``, ``a``, ``b`` (..., 2) broadcast together."""
    p, a, b = (np.asarray(v, dtype=float) for v in (p, a, b))
    ax, ay = a[..., 0], a[..., 1]
    return segment_distance_xy(p[..., 0], p[..., 1], ax, ay, b[..., 0] - ax, b[..., 1] - ay)


def segment_distance_xy(
    x: NDArray, y: NDArray, ax: Any, ay: Any, dx: Any, dy: Any
) -> NDArray[np.float64]:
    """Distance from points (x, y) to the segments [a, a + d], by components (arrays or floats,
    broadcast); a zero-length segment is its point."""
    return np.sqrt(segment_distance_sq_xy(x, y, ax, ay, dx, dy))


def segment_distance_sq_xy(
    x: NDArray, y: NDArray, ax: Any, ay: Any, dx: Any, dy: Any
) -> NDArray[np.float64]:
    """The square of :func:`segment_distance_xy` [m^2] (a minimum over many segments needs one
    square root, not one per segment)."""
    wx, wy = x - ax, y - ay
    den = dx * dx + dy * dy
    t = np.minimum(np.maximum((wx * dx + wy * dy) / np.maximum(den, 1e-300), 0.0), 1.0)
    ex, ey = wx - t * dx, wy - t * dy
    return ex * ex + ey * ey


def _orientation(p: NDArray, q: NDArray, r: NDArray) -> NDArray:
    return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
        r[..., 0] - p[..., 0]
    )


def segments_distance(
    a0: ArrayLike, a1: ArrayLike, b0: ArrayLike, b1: ArrayLike
) -> NDArray[np.float64]:
    """Vectorised distance between segments ``[a0, a1]`` and ``[b0, b1]`` (0 where they cross)."""
    a0, a1, b0, b1 = (np.asarray(v, dtype=float) for v in (a0, a1, b0, b1))
    d = np.minimum.reduce(
        [
            points_segments_distance(a0, b0, b1),
            points_segments_distance(a1, b0, b1),
            points_segments_distance(b0, a0, a1),
            points_segments_distance(b1, a0, a1),
        ]
    )
    o1, o2 = _orientation(a0, a1, b0), _orientation(a0, a1, b1)
    o3, o4 = _orientation(b0, b1, a0), _orientation(b0, b1, a1)
    crossing = (o1 * o2 < 0.0) & (o3 * o4 < 0.0)
    return np.where(crossing, 0.0, d)


def rotate(v: ArrayLike, angle: float | ArrayLike) -> NDArray[np.float64]:
    """Rotate 2-vectors ``v`` (..., 2) counter-clockwise by ``angle`` [rad]."""
    v = np.asarray(v, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


def wrap_angle(a: ArrayLike) -> NDArray[np.float64]:
    """Wrap angles to (-pi, pi]."""
    return -((-np.asarray(a, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi)
