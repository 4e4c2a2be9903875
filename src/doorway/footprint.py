"""Footprint: the base's outline in its own frame, a disc or a convex polygon.

One module owns the base's shape for the planner (covering discs of the polygon, the smooth
model the NLP keeps off walls, panel and obstacles), the plots and the simulator (the polygon
itself). The verifier has its own polygon geometry (:mod:`doorway.verify`) on purpose.

Conventions: base frame x forward, y left; vertices counter-clockwise; lengths in metres.

Covering discs (how planners model non-circular bases: TEB's two circles, Autoware's three,
tud-amr ``mpc_planner``'s ``n_discs``): ``n`` equal discs with centres spaced along an axis,
each covering one slice of the polygon, so every point of the polygon lies in some disc. The
number of discs is the smallest for which the disc radius exceeds the polygon's half-width
across that axis by at most ``tolerance``; a disc base is its own one disc.

Across the axis the discs stand out of the polygon by at most ``tolerance``; along it, the end
discs stand out by nearly half the polygon's width across it. The default axis is the long one
(the polygon's narrowest extent stays tight), which suits a base that can move sideways. A base
that drives only along its x axis crosses a doorway with its y extent across the gap, so
:attr:`doorway.scene.Robot.cover` lays a unicycle's discs along x: a base wider than it is long
covered along its long (y) axis needs its width plus nearly its length of doorway.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from .geometry import points_segments_distance, rotate

Point = tuple[float, float]

COVER_TOLERANCE = 0.015  # [m] covering-disc radius minus the polygon's half-width, at most
MAX_COVER_DISCS = 8  # [-] most covering discs for one footprint


class FootprintError(ValueError):
    """A footprint polygon is not convex, counter-clockwise and simple (the message says why)."""


@dataclass(frozen=True)
class CoverDiscs:
    """Discs whose union holds the footprint: centres in the base frame, one radius."""

    centers: tuple[Point, ...]  # [m] base frame
    radius: float  # [m]

    def __len__(self) -> int:
        return len(self.centers)


@dataclass(frozen=True)
class Footprint:
    """A disc of ``radius`` about the base origin (``vertices`` empty) or a convex polygon."""

    vertices: tuple[Point, ...] = ()  # [m] base frame, counter-clockwise; empty for a disc
    radius: float = 0.0  # [m] disc radius (a disc footprint only)

    @classmethod
    def disc(cls, radius: float) -> Footprint:
        return cls((), float(radius))

    @classmethod
    def polygon(cls, vertices: Sequence[Sequence[float]]) -> Footprint:
        pts = tuple((float(x), float(y)) for x, y in vertices)
        check_polygon(pts)
        return cls(pts, 0.0)

    @property
    def is_disc(self) -> bool:
        return not self.vertices

    @cached_property
    def array(self) -> NDArray[np.float64]:
        """(n, 2) vertices (empty for a disc)."""
        return np.array(self.vertices, dtype=float).reshape(-1, 2)

    # ---- sizes ---------------------------------------------------------------------------------
    @cached_property
    def circumradius(self) -> float:
        """Largest distance from the base origin to the outline [m]."""
        if self.is_disc:
            return self.radius
        return float(np.max(np.hypot(self.array[:, 0], self.array[:, 1])))

    @cached_property
    def width(self) -> float:
        """The narrowest extent over all directions (the width it needs to pass a gap) [m]."""
        if self.is_disc:
            return 2.0 * self.radius
        v = self.array
        best = math.inf
        for i in range(len(v)):
            a, b = v[i], v[(i + 1) % len(v)]
            n = np.array([b[1] - a[1], a[0] - b[0]]) / math.dist(a, b)  # outward normal
            best = min(best, float(np.max((a - v) @ n)))
        return best

    def extent_across(self, axis: Sequence[float]) -> float:
        """The polygon's extent perpendicular to base-frame direction ``axis`` [m]: the gap it
        needs to move along ``axis`` through a doorway."""
        a = np.asarray(axis, dtype=float) / float(np.linalg.norm(axis))
        if self.is_disc:
            return 2.0 * self.radius
        w = self.array @ np.array([-a[1], a[0]])
        return float(w.max() - w.min())

    def passing_width(self, drive: str) -> float:
        """The least doorway this outline needs on a ``drive`` base [m]: a unicycle's y extent
        (it crosses driving along x), an omni base's narrowest extent (any direction)."""
        return self.extent_across((1.0, 0.0)) if drive == "unicycle" else self.width

    def inradius_at(self, p: Sequence[float]) -> float:
        """Distance from a point inside the footprint (base frame) to its outline [m]."""
        if self.is_disc:
            return self.radius - math.hypot(p[0], p[1])
        v = self.array
        q = np.asarray(p, dtype=float)
        return float(np.min(points_segments_distance(q, v, np.roll(v, -1, axis=0))))

    def outside(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """How far base-frame points (P, 2) stand out of the outline [m] (negative: inside): a
        disc's radial excess; a polygon's largest outward offset past an edge's line (its
        distance outside where an edge is nearest, never more)."""
        p = np.asarray(points, dtype=float)
        if self.is_disc:
            return np.hypot(p[:, 0], p[:, 1]) - self.radius
        v = self.array
        e = np.roll(v, -1, axis=0) - v
        n = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.linalg.norm(e, axis=1)[:, None]
        return np.einsum("pvk,vk->pv", p[:, None, :] - v[None], n).max(axis=1)

    def contains(self, p: Sequence[float], margin: float = 0.0) -> bool:
        """Whether base-frame point ``p`` lies inside, at least ``margin`` from the outline."""
        if self.is_disc:
            return math.hypot(p[0], p[1]) <= self.radius - margin
        v = self.array
        e = np.roll(v, -1, axis=0) - v
        cross = e[:, 0] * (p[1] - v[:, 1]) - e[:, 1] * (p[0] - v[:, 0])
        return bool(np.all(cross >= 0.0)) and self.inradius_at(p) >= margin

    # ---- the planner's model ---------------------------------------------------------------------
    @cached_property
    def cover(self) -> CoverDiscs:
        """The covering discs along the long axis (see the module docstring; the planner uses
        :attr:`doorway.scene.Robot.cover`, which also knows the drive)."""
        return self.covering_discs()

    def covering_discs(
        self, tolerance: float = COVER_TOLERANCE, axis: Sequence[float] | None = None
    ) -> CoverDiscs:
        """Discs along ``axis`` (a base-frame direction; None: the long axis) covering the
        polygon, radius at most ``tolerance`` [m] over its half-extent across the axis (when
        :data:`MAX_COVER_DISCS` allow)."""
        if self.is_disc:
            return CoverDiscs(((0.0, 0.0),), self.radius)
        v = self.array
        centre = 0.5 * (v.min(axis=0) + v.max(axis=0))
        if axis is None:
            # the long axis: among the base axes and the edges' directions, the one across
            # which the polygon is narrowest (a rectangle's length)
            axes = [np.array([1.0, 0.0]), np.array([0.0, 1.0])]
            for i in range(len(v)):
                d = v[(i + 1) % len(v)] - v[i]
                axes.append(d / np.linalg.norm(d))
            axis = min(axes, key=self.extent_across)
        axis = np.asarray(axis, dtype=float) / float(np.linalg.norm(axis))
        half = 0.5 * self.extent_across(axis)
        normal = np.array([-axis[1], axis[0]])
        s = (v - centre) @ axis
        for n in range(1, MAX_COVER_DISCS + 1):
            cover = _slices_cover(v, centre, axis, normal, s.min(), s.max(), n)
            if cover.radius - half <= tolerance:
                break
        return cover

    # ---- world placement -----------------------------------------------------------------------
    def world_vertices(self, x: float, y: float, heading: float) -> NDArray[np.float64]:
        """(n, 2) polygon vertices at base pose (x, y, heading) [m]; for a disc, 48 points."""
        if self.is_disc:
            a = np.linspace(0.0, 2.0 * math.pi, 48, endpoint=False)
            local = self.radius * np.column_stack([np.cos(a), np.sin(a)])
        else:
            local = self.array
        return rotate(local, heading) + np.array([x, y])

    def distance_to_segment(
        self, pose: Sequence[float], a: Sequence[float], b: Sequence[float]
    ) -> float:
        """Distance from the footprint at ``pose`` to segment [a, b]; 0 if they overlap [m]."""
        if self.is_disc:
            d = float(points_segments_distance(np.asarray(pose[:2], dtype=float), a, b))
            return max(0.0, d - self.radius)
        poly = self.world_vertices(*pose)
        if _segment_hits_polygon(poly, np.asarray(a, float), np.asarray(b, float)):
            return 0.0
        nxt = np.roll(poly, -1, axis=0)
        d1 = points_segments_distance(poly, np.asarray(a, float), np.asarray(b, float))
        d2 = points_segments_distance(np.asarray([a, b], dtype=float)[:, None, :], poly, nxt)
        return float(min(d1.min(), d2.min()))

    def distance_to_point(self, pose: Sequence[float], p: Sequence[float]) -> float:
        """Distance from the footprint at ``pose`` to point ``p``; 0 inside [m]."""
        return self.distance_to_segment(pose, p, p)


def _slices_cover(v, centre, axis, normal, s_lo, s_hi, n) -> CoverDiscs:
    """n discs covering the polygon ``v`` cut into n equal slices along ``axis``."""
    edges = np.linspace(s_lo, s_hi, n + 1)
    centers, radius = [], 0.0
    nxt = np.roll(v, -1, axis=0)
    for i in range(n):
        lo, hi = edges[i], edges[i + 1]
        pts = _clip_slab(v, nxt, centre, axis, lo, hi)
        w = (pts - centre) @ normal
        c = centre + 0.5 * (lo + hi) * axis + 0.5 * (w.max() + w.min()) * normal
        radius = max(radius, float(np.max(np.hypot(*(pts - c).T))))
        centers.append((float(c[0]), float(c[1])))
    return CoverDiscs(tuple(centers), radius)


def _clip_slab(v, nxt, centre, axis, lo, hi) -> NDArray[np.float64]:
    """Vertices of the convex polygon ``v`` clipped to lo <= (p - centre).axis <= hi."""
    s0, s1 = (v - centre) @ axis, (nxt - centre) @ axis
    pts = [v[(s0 >= lo) & (s0 <= hi)]]
    for cut in (lo, hi):
        cross = (s0 - cut) * (s1 - cut) < 0.0
        t = (cut - s0[cross]) / (s1[cross] - s0[cross])
        pts.append(v[cross] + t[:, None] * (nxt[cross] - v[cross]))
    return np.vstack(pts)


def _segment_hits_polygon(poly: NDArray, a: NDArray, b: NDArray) -> bool:
    """Whether segment [a, b] meets the convex polygon (either end inside or an edge crossed)."""
    nxt = np.roll(poly, -1, axis=0)
    e = nxt - poly
    for p in (a, b):
        cross = e[:, 0] * (p[1] - poly[:, 1]) - e[:, 1] * (p[0] - poly[:, 0])
        if np.all(cross >= 0.0):
            return True
    d = b - a
    o1 = d[0] * (poly[:, 1] - a[1]) - d[1] * (poly[:, 0] - a[0])
    o2 = d[0] * (nxt[:, 1] - a[1]) - d[1] * (nxt[:, 0] - a[0])
    o3 = e[:, 0] * (a[1] - poly[:, 1]) - e[:, 1] * (a[0] - poly[:, 0])
    o4 = e[:, 0] * (b[1] - poly[:, 1]) - e[:, 1] * (b[0] - poly[:, 0])
    return bool(np.any((o1 * o2 < 0.0) & (o3 * o4 < 0.0)))


def check_polygon(pts: Sequence[Point]) -> None:
    """Raise :class:`FootprintError` unless ``pts`` is a simple, convex, counter-clockwise polygon
    of at least three distinct vertices."""
    n = len(pts)
    if n < 3:
        raise FootprintError(f"has {n} vertices; a polygon needs at least 3")
    v = np.array(pts, dtype=float)
    e = np.roll(v, -1, axis=0) - v
    if np.any(np.hypot(e[:, 0], e[:, 1]) < 1e-6):
        raise FootprintError("repeats a vertex (two consecutive vertices coincide)")
    area2 = float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
    turns = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
    # a convex polygon turns one way at every vertex and winds once
    heading = np.arctan2(e[:, 1], e[:, 0])
    winding = float(np.sum(np.angle(np.exp(1j * (np.roll(heading, -1) - heading)))))
    if np.all(turns <= 1e-12) and area2 < 0.0:
        raise FootprintError("is clockwise; list the vertices counter-clockwise")
    if np.any(turns < -1e-12) or abs(winding - 2.0 * math.pi) > 1e-6:
        raise FootprintError(
            "is not convex or intersects itself; give the convex outline, counter-clockwise"
        )
    if area2 <= 1e-9:
        raise FootprintError("has no area")
