"""Geometry properties: segment distances against brute force; symbolic vs numpy clearance."""

import casadi as ca
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from doorway.geometry import point_segment_distance, points_segments_distance, segments_distance
from doorway.planning.terms.equations import paper_closest_point, segment_distance_sq

coord = st.floats(-3.0, 3.0, allow_nan=False)
point = st.tuples(coord, coord)


def brute_point_segment(p, a, b, n=4001):
    s = np.linspace(0.0, 1.0, n)[:, None]
    pts = np.asarray(a) + s * (np.asarray(b) - np.asarray(a))
    return np.min(np.linalg.norm(pts - np.asarray(p), axis=1))


@settings(max_examples=200, deadline=None)
@given(point, point, point)
def test_point_segment_distance_matches_brute_force(p, a, b):
    d = point_segment_distance(p, a, b)
    brute = brute_point_segment(p, a, b)
    seg_len = np.linalg.norm(np.subtract(b, a))
    # brute force samples the segment every seg_len/4000: it can only over-estimate, by at most that
    assert d <= brute + 1e-9
    assert brute - d <= seg_len / 4000 + 1e-9
    assert np.isclose(points_segments_distance(p, a, b), d)


@settings(max_examples=100, deadline=None)
@given(point, point, point, point)
def test_segments_distance_matches_brute_force(a0, a1, b0, b1):
    s = np.linspace(0.0, 1.0, 401)[:, None]
    pa = np.asarray(a0) + s * (np.subtract(a1, a0))
    brute = min(point_segment_distance(p, b0, b1) for p in pa)
    d = float(segments_distance(a0, a1, b0, b1))
    assert d <= brute + 1e-9
    assert brute - d <= np.linalg.norm(np.subtract(a1, a0)) / 400 + 1e-9


@settings(max_examples=100, deadline=None)
@given(point, point, point)
def test_symbolic_clearance_equals_numpy(p, a, b):
    if np.linalg.norm(np.subtract(b, a)) < 1e-3:
        return
    P, A, B = ca.SX.sym("p", 2), ca.SX.sym("a", 2), ca.SX.sym("b", 2)
    f = ca.Function("f", [P, A, B], [segment_distance_sq(P, A, B)])
    g = ca.Function("g", [P, A, B], [paper_closest_point(P, A, B)])
    d = point_segment_distance(p, a, b)
    assert np.isclose(float(f(p, a, b)), d**2, atol=1e-9)
    closest = np.asarray(g(p, a, b)).ravel()
    assert np.isclose(np.linalg.norm(np.asarray(p) - closest), d, atol=1e-9)
