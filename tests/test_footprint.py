"""Footprint properties on random convex polygons: the covering discs hold the polygon and are
no fatter than COVER_TOLERANCE beyond its half-width, ``width`` is the narrowest extent,
``distance_to_segment`` is a distance (brute force, rigid motions), and check_polygon refuses
every outline that is not a simple convex counter-clockwise polygon."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from doorway.footprint import (
    COVER_TOLERANCE,
    MAX_COVER_DISCS,
    Footprint,
    FootprintError,
    check_polygon,
)

poses = st.tuples(
    st.floats(-5.0, 5.0), st.floats(-5.0, 5.0), st.floats(-math.pi, math.pi)
)  # [m, m, rad]
far_coord = st.floats(-2.5, 2.5, allow_nan=False, allow_infinity=False)  # [m] world frame


def convex_hull(pts: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (Andrew's monotone chain), collinear points dropped."""
    p = sorted({(float(x), float(y)) for x, y in pts})

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def chain(seq):
        out: list[tuple[float, float]] = []
        for q in seq:
            while len(out) >= 2 and cross(out[-2], out[-1], q) <= 0.0:
                out.pop()
            out.append(q)
        return out

    lower, upper = chain(p), chain(reversed(p))
    return np.array(lower[:-1] + upper[:-1], dtype=float)


@st.composite
def polygons(draw) -> np.ndarray:
    """A convex CCW polygon: the hull of 3-12 random points in a random box (0.05-1.6 m sides,
    turned, off the origin), base frame [m]; degenerate hulls are redrawn."""
    n = draw(st.integers(3, 12))
    sides = draw(st.tuples(st.floats(0.05, 1.6), st.floats(0.05, 1.6)))
    turn = draw(st.floats(-math.pi, math.pi))
    shift = draw(st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3)))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    c, s = math.cos(turn), math.sin(turn)
    pts = (rng.uniform(-0.5, 0.5, (n, 2)) * sides) @ np.array([[c, s], [-s, c]]) + shift
    v = convex_hull(pts)
    assume(len(v) >= 3)
    e = np.roll(v, -1, axis=0) - v
    turns = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
    # well conditioned: no tiny edge, no nearly collinear vertex, some area
    assume(np.min(np.hypot(e[:, 0], e[:, 1])) > 1e-3 and np.min(turns) > 1e-6)
    assume(area(v) > 1e-3)
    return v


def area(v: np.ndarray) -> float:
    return 0.5 * float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))


def inside(v: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(...,) whether points p (..., 2) lie in the CCW convex polygon v (half-planes)."""
    e = np.roll(v, -1, axis=0) - v
    rel = p[..., None, :] - v
    cross = e[:, 0] * rel[..., 1] - e[:, 1] * rel[..., 0]
    return np.all(cross >= -1e-12, axis=-1)


def place(v: np.ndarray, pose) -> np.ndarray:
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    return v @ np.array([[c, s], [-s, c]]) + np.array([x, y])


def samples_of(v: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Vertices, points along every edge and random interior points of polygon ``v``."""
    nxt = np.roll(v, -1, axis=0)
    s = np.linspace(0.0, 1.0, 41)[:, None, None]
    edge = (v + s * (nxt - v)).reshape(-1, 2)
    w = rng.dirichlet(np.ones(len(v)), size=300)
    return np.vstack([v, edge, w @ v])


# ---- covering discs --------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(polygons(), poses, st.integers(0, 2**32 - 1))
def test_every_point_of_the_polygon_lies_in_a_covering_disc(v, pose, seed):
    fp = Footprint.polygon(v.tolist())
    cover = fp.cover
    assert 1 <= len(cover) <= MAX_COVER_DISCS
    world = place(samples_of(v, np.random.default_rng(seed)), pose)
    centres = place(np.array(cover.centers), pose)
    d = np.linalg.norm(world[:, None, :] - centres[None, :, :], axis=-1).min(axis=1)
    assert np.max(d) <= cover.radius + 1e-9


@settings(max_examples=60, deadline=None)
@given(polygons())
def test_covering_disc_radius_is_the_half_width_plus_at_most_the_tolerance(v):
    fp = Footprint.polygon(v.tolist())
    cover = fp.cover
    half = 0.5 * fp.width  # the half-width across the long axis (the narrowest direction)
    assert cover.radius >= half - 1e-9  # a disc narrower than the polygon cannot hold a slice
    if len(cover) < MAX_COVER_DISCS:
        assert cover.radius - half <= COVER_TOLERANCE + 1e-12
    assert len(fp.covering_discs(tolerance=10.0)) == 1  # a loose tolerance: one disc


directions = st.floats(-math.pi, math.pi)  # [rad] a base-frame axis


@settings(max_examples=60, deadline=None)
@given(polygons(), directions, st.integers(0, 2**32 - 1))
def test_discs_along_any_axis_hold_the_polygon_and_stay_tight_across_it(v, phi, seed):
    fp = Footprint.polygon(v.tolist())
    axis = (math.cos(phi), math.sin(phi))
    cover = fp.covering_discs(axis=axis)
    pts = samples_of(v, np.random.default_rng(seed))
    d = np.linalg.norm(pts[:, None, :] - np.array(cover.centers)[None], axis=-1).min(axis=1)
    assert np.max(d) <= cover.radius + 1e-9
    normal = np.array([-axis[1], axis[0]])
    across = v @ normal
    assert fp.extent_across(axis) == pytest.approx(float(across.max() - across.min()))
    if len(cover) < MAX_COVER_DISCS:
        assert cover.radius <= 0.5 * fp.extent_across(axis) + COVER_TOLERANCE + 1e-12


@settings(max_examples=60, deadline=None)
@given(st.floats(0.2, 1.2), st.floats(0.2, 1.2))
def test_a_rectangle_covered_along_x_needs_at_most_its_y_extent_plus_the_tolerance(length, width):
    """What a unicycle's discs (doorway.scene.Robot.cover) promise through a doorway."""
    hx, hy = length / 2, width / 2
    fp = Footprint.polygon([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    cover = fp.covering_discs(axis=(1.0, 0.0))
    ys = np.array(cover.centers)[:, 1]
    if len(cover) < MAX_COVER_DISCS:
        assert np.max(np.abs(ys)) + cover.radius <= hy + COVER_TOLERANCE + 1e-9


def test_a_disc_is_its_own_cover_and_a_square_needs_one_disc():
    cover = Footprint.disc(0.3).cover
    assert cover.centers == ((0.0, 0.0),) and cover.radius == 0.3
    square = Footprint.polygon([[0.2, 0.2], [-0.2, 0.2], [-0.2, -0.2], [0.2, -0.2]])
    # one disc of the half-diagonal 0.283 m overshoots the half-width 0.2 m: more discs
    assert square.cover.radius - 0.2 <= COVER_TOLERANCE or len(square.cover) == MAX_COVER_DISCS


def test_husky_rectangle_cover():
    """The Husky's 0.99 x 0.67 m outline: discs along x, each at most 1.5 cm over 0.335 m."""
    fp = Footprint.polygon([[0.495, 0.335], [-0.495, 0.335], [-0.495, -0.335], [0.495, -0.335]])
    assert fp.width == pytest.approx(0.67)
    cover = fp.cover
    assert cover.radius - 0.335 <= COVER_TOLERANCE
    ys = [c[1] for c in cover.centers]
    assert max(abs(y) for y in ys) < 1e-12  # along the long (x) axis


# ---- width -----------------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(polygons())
def test_width_is_the_narrowest_extent_over_all_directions(v):
    fp = Footprint.polygon(v.tolist())
    n_dir = 7200
    a = np.linspace(0.0, math.pi, n_dir, endpoint=False)
    proj = v @ np.stack([np.cos(a), np.sin(a)])  # (n, directions)
    extents = proj.max(axis=0) - proj.min(axis=0)
    brute = float(extents.min())
    diameter = float(np.max(np.linalg.norm(v[:, None] - v[None], axis=-1)))
    # the extent changes with direction at most at the diameter's rate [m/rad]
    assert fp.width <= brute + 1e-9
    assert brute - fp.width <= diameter * (math.pi / n_dir) + 1e-9


# ---- distance to a segment -------------------------------------------------------------------


def point_polygon_distance(v: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(m,) distance from points p (m, 2) to the convex polygon v, 0 inside (written here)."""
    nxt = np.roll(v, -1, axis=0)
    d = nxt - v  # (n, 2)
    w = p[:, None, :] - v[None]  # (m, n, 2)
    t = np.clip(np.sum(w * d, axis=-1) / np.sum(d * d, axis=-1), 0.0, 1.0)
    to_edges = np.linalg.norm(w - t[..., None] * d, axis=-1).min(axis=1)
    return np.where(inside(v, p), 0.0, to_edges)


def sampled_distance(v: np.ndarray, a: np.ndarray, b: np.ndarray, n: int) -> float:
    """Polygon-to-segment distance as the least polygon distance of n points along [a, b]."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    return float(point_polygon_distance(v, a + s * (b - a)).min())


@settings(max_examples=60, deadline=None)
@given(polygons(), poses, st.tuples(far_coord, far_coord), st.tuples(far_coord, far_coord))
def test_distance_to_segment_matches_dense_sampling(v, pose, a, b):
    fp = Footprint.polygon(v.tolist())
    pose = (pose[0] * 0.2, pose[1] * 0.2, pose[2])  # keep the base near the segment
    a, b = np.array(a), np.array(b)
    d = fp.distance_to_segment(pose, a, b)
    n = 4001
    brute = sampled_distance(place(v, pose), a, b, n)
    spacing = float(np.linalg.norm(b - a)) / (n - 1)
    # the distance to a convex set is 1-Lipschitz along the segment: the samples over-estimate
    # the least distance by at most half a spacing
    assert d >= 0.0
    assert d <= brute + 1e-9
    assert brute - d <= 0.5 * spacing + 1e-9


@settings(max_examples=60, deadline=None)
@given(
    polygons(),
    poses,
    st.tuples(far_coord, far_coord),
    st.tuples(far_coord, far_coord),
    st.floats(-math.pi, math.pi),
    st.tuples(st.floats(-20.0, 20.0), st.floats(-20.0, 20.0)),
)
def test_distance_to_segment_is_invariant_under_a_rigid_motion(v, pose, a, b, phi, shift):
    fp = Footprint.polygon(v.tolist())
    pose = (pose[0] * 0.2, pose[1] * 0.2, pose[2])
    c, s = math.cos(phi), math.sin(phi)

    def move(p):
        return (c * p[0] - s * p[1] + shift[0], s * p[0] + c * p[1] + shift[1])

    moved_pose = (*move(pose[:2]), pose[2] + phi)
    d0 = fp.distance_to_segment(pose, a, b)
    d1 = fp.distance_to_segment(moved_pose, move(a), move(b))
    assert d1 == pytest.approx(d0, abs=1e-9)
    # the point version is a zero-length segment
    assert fp.distance_to_point(pose, a) == pytest.approx(
        fp.distance_to_point(moved_pose, move(a)), abs=1e-9
    )


def test_disc_distance_to_segment():
    disc = Footprint.disc(0.3)
    assert disc.distance_to_segment((0.0, 0.0, 1.0), (1.0, -1.0), (1.0, 1.0)) == pytest.approx(0.7)
    assert disc.distance_to_segment((0.0, 0.0, 0.0), (0.1, -1.0), (0.1, 1.0)) == 0.0


# ---- check_polygon refuses -------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(polygons())
def test_check_polygon_accepts_convex_ccw_and_refuses_its_mirror_order(v):
    check_polygon([tuple(p) for p in v])
    with pytest.raises(FootprintError, match="clockwise"):
        check_polygon([tuple(p) for p in v[::-1]])


@settings(max_examples=40, deadline=None)
@given(polygons(), st.integers(0, 11), st.floats(1e-3, 0.05))
def test_check_polygon_refuses_a_dent(v, i, depth):
    """A vertex moved across its neighbours' chord (into the polygon) is a reflex vertex."""
    assume(len(v) >= 4)  # a triangle with a vertex moved inward is still a triangle
    i %= len(v)
    prev, nxt = v[i - 1], v[(i + 1) % len(v)]
    chord = nxt - prev
    inward = np.array([-chord[1], chord[0]]) / np.linalg.norm(chord)  # left of prev -> next
    dented = v.copy()
    dented[i] = 0.5 * (prev + nxt) + depth * inward
    with pytest.raises(FootprintError, match="not convex"):
        check_polygon([tuple(p) for p in dented])


@settings(max_examples=40, deadline=None)
@given(polygons(), st.integers(0, 11))
def test_check_polygon_refuses_a_repeated_vertex(v, i):
    i %= len(v)
    repeated = [tuple(p) for p in v]
    repeated.insert(i, repeated[i])
    with pytest.raises(FootprintError, match="repeats a vertex"):
        check_polygon(repeated)


@settings(max_examples=40, deadline=None)
@given(polygons(), st.integers(0, 11))
def test_check_polygon_refuses_a_bow_tie(v, i):
    """Two neighbouring vertices of a convex polygon swapped: the outline crosses itself."""
    assume(len(v) >= 4)
    i %= len(v)
    j = (i + 1) % len(v)
    tie = v.copy()
    tie[[i, j]] = tie[[j, i]]
    with pytest.raises(FootprintError):
        check_polygon([tuple(p) for p in tie])


@pytest.mark.parametrize(
    ("pts", "why"),
    [
        ([(0, 0), (1, 1), (1, 0), (0, 1)], "not convex"),  # bow-tie
        # pentagram: turns the same way at every vertex but winds twice
        (
            [(math.cos(a), math.sin(a)) for a in np.radians([90, 234, 18, 162, 306])],
            "intersects itself",
        ),
        ([(0, 0), (1, 0), (2, 0)], "area|not convex"),  # collinear
        ([(0, 0), (1, 0), (1, 0), (0, 1)], "repeats a vertex"),
        ([(0, 0), (1, 0)], "at least 3"),
        ([(0, 0), (1, 0), (0.5, 1e-12)], "area"),  # a sliver
    ],
)
def test_check_polygon_refuses(pts, why):
    with pytest.raises(FootprintError, match=why):
        check_polygon(pts)
    with pytest.raises(FootprintError):
        Footprint.polygon(pts)
