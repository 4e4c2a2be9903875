"""Symbolic (CasADi) cost and constraint terms, named after the paper's equations.

- :func:`handle_position` / :func:`handle_distance_sq`: paper eqs. 3-4.
- :func:`manipulation_penalty`: paper eq. 6, C_manip = (max(0, d^2 - r_max^2) +
  max(0, r_min^2 - d^2)) * |omega_door|.
- :func:`paper_closest_point`: paper eqs. 7-8 (projection parameter and the three cases).
- :func:`segment_distance_sq`: the same closest point written with a clamp, which is
  continuously differentiable in the base position (used by the robust formulation).
- :func:`door_clearance`: paper eq. 12, ``||p_base - p_closest||^2 - (R_base + d_s)^2 >= 0``.
"""

from __future__ import annotations

import casadi as ca

from ...scene import Door

Vec = ca.SX


def handle_position(theta_door: Vec, door: Door, distance: float | None = None) -> Vec:
    """p_handle = p_hinge + d_handle [cos theta_door, sin theta_door] (paper eq. 3)."""
    d = door.handle_distance if distance is None else distance
    return ca.vertcat(
        door.hinge[0] + d * ca.cos(theta_door), door.hinge[1] + d * ca.sin(theta_door)
    )


def handle_distance_sq(p_base: Vec, theta_door: Vec, door: Door) -> Vec:
    """d_k^2 = ||p_base - p_handle||^2 (paper eq. 4, squared) [m^2]."""
    diff = p_base - handle_position(theta_door, door)
    return ca.dot(diff, diff)


def manipulation_penalty(
    d_sq: Vec, omega_door: Vec, r_min: float, r_max: float, smoothing: float = 0.0
) -> Vec:
    """C_manip of paper eq. 6.

    With ``smoothing == 0`` exactly as written (non-smooth max and abs). With ``smoothing = eps``
    > 0, max(0, z) -> (z + sqrt(z^2 + eps^2)) / 2 and |w| -> sqrt(w^2 + eps^2) - eps, which are
    twice differentiable and within eps of the originals.
    """
    if smoothing <= 0.0:
        outside = ca.fmax(0.0, d_sq - r_max**2) + ca.fmax(0.0, r_min**2 - d_sq)
        return outside * ca.fabs(omega_door)
    eps = smoothing

    def smooth_max0(z: Vec) -> Vec:
        return 0.5 * (z + ca.sqrt(z**2 + eps**2))

    outside = smooth_max0(d_sq - r_max**2) + smooth_max0(r_min**2 - d_sq)
    return outside * (ca.sqrt(omega_door**2 + eps**2) - eps)


def paper_closest_point(p: Vec, a: Vec, b: Vec) -> Vec:
    """Closest point of segment [a, b] to p with the paper's three cases (eqs. 7-8)."""
    v = b - a
    w = p - a
    t = ca.dot(w, v) / ca.dot(v, v)
    return ca.if_else(t < 0.0, a, ca.if_else(t > 1.0, b, a + t * v))


def segment_distance_sq(p: Vec, a: Vec, b: Vec) -> Vec:
    """Squared distance from p to segment [a, b], with the projection clamped to [0, 1]."""
    v = b - a
    w = p - a
    t = ca.fmin(1.0, ca.fmax(0.0, ca.dot(w, v) / ca.dot(v, v)))
    diff = w - t * v
    return ca.dot(diff, diff)


def door_clearance(p_base: Vec, a: Vec, b: Vec, radius: float, *, paper: bool = False) -> Vec:
    """||p_base - p_closest||^2 - radius^2, to be kept >= 0 (paper eq. 12) [m^2]."""
    if paper:
        diff = p_base - paper_closest_point(p_base, a, b)
        return ca.dot(diff, diff) - radius**2
    return segment_distance_sq(p_base, a, b) - radius**2


def disc_clearance(p_base: Vec, center: tuple[float, float], radius: float) -> Vec:
    """||p_base - c||^2 - radius^2 >= 0 for a disc obstacle (radius includes the base's) [m^2]."""
    diff = p_base - ca.vertcat(*center)
    return ca.dot(diff, diff) - radius**2
