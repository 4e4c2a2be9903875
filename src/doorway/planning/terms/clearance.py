"""Clearance terms: the base's footprint against the panel, the walls and the disc obstacles
(paper eq. 12), at the knots and at the intervals' midpoints, and the scene's bounds box (the
footprint's corners inside it, as from a wall).

The footprint is held by covering discs (one disc for a disc base): each disc's centre
``p + R(theta) c_i`` keeps ``R + d_s`` from every segment and disc. Panel and walls are slabs
(``[door] thickness``, ``[wall] thickness``): the panel's segment is kept ``R + d_s`` plus half
its thickness away (a capsule about its mid-plane); each wall is its mid-line, ended half a
thickness before the jamb, kept ``R + d_s`` plus half the wall's thickness away, plus the jamb's
end face (the segment across the wall at the doorway) kept ``R + d_s`` away — the slab to within
a quarter of its half-thickness near the jamb's corners, without narrowing the doorway.
"""

from __future__ import annotations

import math

import casadi as ca

from ..formulation import Formulation
from .base import PATH, STEPS, Param, Stage, Term, body_point, constraint
from .equations import door_clearance

HINGE = Param("hinge", 2, lambda d: d.scene.door.hinge)
RADIUS = Param("clearance_radius", 1, lambda d: d.scene.robot.clearance_radius)  # R_base + d_s
# hinge -> handle (paper) or hinge -> free edge: the panel segment kept clear
SEGMENT = Param(
    "segment_length",
    1,
    lambda d: (
        d.scene.door.handle_distance if d.form.door_segment == "handle" else d.scene.door.width
    ),
)
FACE_MIN = 1e-4  # [m] least half-length of a jamb's end face (a wall without thickness)


def _directions(d) -> tuple[tuple[float, float], tuple[float, float]]:
    """Unit vectors along the closed panel (hinge -> far jamb) and across the wall."""
    ex, ey = d.scene.door.direction(d.scene.door.closed_angle)
    return (ex, ey), (-ey, ex)


def wall_line(d, i: int, end: int) -> tuple[float, float]:
    """End ``end`` of wall ``i``'s mid-line, ended half a wall thickness before its jamb [m]."""
    (ex, ey), _ = _directions(d)
    x, y = d.scene.wall_segments[i][end]
    h = 0.5 * d.scene.wall_thickness
    if (i, end) == (0, 1):  # the hinge-side jamb
        return (x - h * ex, y - h * ey)
    if (i, end) == (1, 0):  # the far jamb
        return (x + h * ex, y + h * ey)
    return (x, y)


def jamb_face(d, i: int, end: int) -> tuple[float, float]:
    """End ``end`` (0: -normal side, 1: +normal side) of jamb ``i``'s end face [m]."""
    _, (nx, ny) = _directions(d)
    x, y = d.scene.wall_segments[0][1] if i == 0 else d.scene.wall_segments[1][0]
    h = max(0.5 * d.scene.wall_thickness, FACE_MIN) * (1.0 if end else -1.0)
    return (x + h * nx, y + h * ny)


WALLS = tuple(
    Param(f"wall{i}_{end}", 2, lambda d, i=i, j=j: wall_line(d, i, j))
    for i in range(2)
    for j, end in enumerate("ab")
)
FACES = tuple(
    Param(f"jamb{i}_{end}", 2, lambda d, i=i, j=j: jamb_face(d, i, j))
    for i in range(2)
    for j, end in enumerate("ab")
)
PANEL_RADIUS = Param(
    "panel_radius",
    1,
    lambda d: d.scene.robot.clearance_radius + 0.5 * d.scene.door.thickness,
)
WALL_RADIUS = Param(
    "wall_radius", 1, lambda d: d.scene.robot.clearance_radius + 0.5 * d.scene.wall_thickness
)
BOX = Param("bounds", 4, lambda d: [*d.scene.bounds[0], *d.scene.bounds[1]])  # x_lo .. y_hi


def cover_params(n: int) -> tuple[Param, ...]:
    """The centres of ``n`` covering discs in the base frame."""
    return tuple(
        Param(f"cover{i}", 2, lambda d, i=i: d.scene.robot.cover.centers[i]) for i in range(n)
    )


def disc_params(n: int) -> tuple[Param, ...]:
    """Centre and radius (its own plus R_base + d_s) of ``n`` disc obstacles."""
    out = []
    for i in range(n):
        out.append(Param(f"disc{i}_c", 2, lambda d, i=i: d.scene.obstacles[i].center))
        out.append(
            Param(
                f"disc{i}_r",
                1,
                lambda d, i=i: d.scene.robot.clearance_radius + d.scene.obstacles[i].radius,
            )
        )
    return tuple(out)


def covering_discs(xp: ca.SX, p, covers: int, discs: int, paper: bool) -> ca.SX:
    """Paper eq. 12 for each covering disc of the footprint: panel, walls (mid-lines and jamb
    faces), disc obstacles [m^2]."""
    hinge, radius = p["hinge"], p["clearance_radius"]
    edge = hinge + p["segment_length"] * ca.vertcat(ca.cos(xp[3]), ca.sin(xp[3]))
    rows = []
    for i in range(covers):
        q = body_point(xp, p[f"cover{i}"])
        rows.append(door_clearance(q, hinge, edge, p["panel_radius"], paper=paper))
        for w in range(2):
            a, b = p[f"wall{w}_a"], p[f"wall{w}_b"]
            rows.append(door_clearance(q, a, b, p["wall_radius"], paper=paper))
        for w in range(2):
            a, b = p[f"jamb{w}_a"], p[f"jamb{w}_b"]
            rows.append(door_clearance(q, a, b, radius, paper=paper))
        for j in range(discs):
            diff = q - p[f"disc{j}_c"]
            rows.append(ca.dot(diff, diff) - p[f"disc{j}_r"] ** 2)
    return ca.vertcat(*rows)


def _params(covers: int, discs: int) -> tuple[Param, ...]:
    return (
        HINGE,
        SEGMENT,
        RADIUS,
        PANEL_RADIUS,
        WALL_RADIUS,
        *cover_params(covers),
        *WALLS,
        *FACES,
        *disc_params(discs),
    )


def clearance(form: Formulation, covers: int, discs: int) -> Term:
    """The footprint's clearance at every knot after the start (the start pose is checked by the
    scene's validation)."""
    paper = form.clearance == "paper"

    def at_knot(s: Stage, p) -> ca.SX:
        return covering_discs(s.xp, p, covers, discs, paper)

    return constraint("clearance", at_knot, 0.0, math.inf, PATH, _params(covers, discs))


def midpoint_clearance(form: Formulation, covers: int, discs: int) -> Term:
    """The same at every interval's midpoint (the state the model reaches after half a step)."""
    paper = form.clearance == "paper"

    def at_midpoint(s: Stage, p) -> ca.SX:
        return covering_discs(s.midpoint, p, covers, discs, paper)

    return constraint("clearance_mid", at_midpoint, 0.0, math.inf, STEPS, _params(covers, discs))


def vertex_params(n: int) -> tuple[Param, ...]:
    """The footprint polygon's ``n`` corners in the base frame."""
    return tuple(
        Param(f"vertex{i}", 2, lambda d, i=i: d.scene.robot.shape.vertices[i]) for i in range(n)
    )


MARGIN = Param("safety_margin", 1, lambda d: d.scene.robot.safety_margin)  # d_s [m]


def bounds(form: Formulation, vertices: int) -> Term:
    """The whole base inside the scene's ``[bounds]`` box, ``d_s`` in from its sides, as from a
    wall (a corridor's walls are given as the box): each corner of the footprint polygon (a
    convex polygon is inside a box when its corners are), or the disc base's centre ``R + d_s``
    in [m]. With ``form.bounds == "centre"``, the paper's state box (eqs. 14-15): the base
    centre inside."""
    if form.bounds == "centre":

        def centre_in_box(s: Stage, p) -> ca.SX:
            x, box = s.x, p["bounds"]
            return ca.vertcat(x[0] - box[0], box[1] - x[0], x[1] - box[2], box[3] - x[1])

        return constraint("bounds", centre_in_box, 0.0, math.inf, PATH, [BOX])

    def in_box(s: Stage, p) -> ca.SX:
        box = p["bounds"]
        if vertices:
            points, inset = (
                [body_point(s.xp, p[f"vertex{i}"]) for i in range(vertices)],
                p["safety_margin"],
            )
        else:
            points, inset = [s.xp[:2]], p["clearance_radius"]
        rows = []
        for q in points:
            rows += [q[0] - box[0], box[1] - q[0], q[1] - box[2], box[3] - q[1]]
        return ca.vertcat(*rows) - inset

    params = (BOX, RADIUS, MARGIN, *vertex_params(vertices))
    return constraint("bounds", in_box, 0.0, math.inf, PATH, params)


# A door closer (``[door] closer_stiffness`` > 0) swings the let-go panel shut: from the
# schedule's last contact on, the footprint keeps clear of every angle between the one the door
# was let go at and closed. The sweep is sampled at CLOSER_SAMPLES panel angles; between two of
# them a disc of radius R kept R off both sampled panels can still reach into the sweep by the
# sag (W + R) W alpha^2 / 2R near the free edge (alpha half the spacing): 6.8 mm for a 90 deg
# swing of a 0.915 m door over 12 spacings and R = 0.37 m, 27 mm for 180 deg. The discs keep
# 1.5 times that more, at least CLOSER_MARGIN.
CLOSER_SAMPLES = 13
CLOSER_MARGIN = 0.015  # [m]
WIDTH = Param("door_width", 1, lambda d: d.scene.door.width)


def closer_radius(scene) -> float:
    """R + d_s, half the panel and the sampling's margin [m] (see CLOSER_SAMPLES)."""
    door = scene.door
    radius = scene.robot.clearance_radius + 0.5 * door.thickness
    alpha = 0.5 * abs(door.swing) / (CLOSER_SAMPLES - 1)
    sag = (door.width + radius) * door.width * alpha**2 / (2.0 * radius)
    return radius + max(CLOSER_MARGIN, 1.5 * sag)


CLOSER_RADIUS = Param("closer_radius", 1, lambda d: closer_radius(d.scene))


def closer_sweep(covers: int) -> Term:
    """Each covering disc clear of the panel at CLOSER_SAMPLES angles from closed to the knot's
    door angle, on the knots after the door is let go (phase ``released``) [m^2]."""

    def rows(s: Stage, p) -> ca.SX:
        hinge, closed = p["hinge"], p["closed_angle"]
        out = []
        for j in range(CLOSER_SAMPLES):
            a = closed + (j / (CLOSER_SAMPLES - 1)) * (s.xp[3] - closed)
            edge = hinge + p["door_width"] * ca.vertcat(ca.cos(a), ca.sin(a))
            for i in range(covers):
                q = body_point(s.xp, p[f"cover{i}"])
                out.append(door_clearance(q, hinge, edge, p["closer_radius"]))
        return ca.vertcat(*out)

    params = (HINGE, WIDTH, CLOSER_RADIUS, *cover_params(covers))
    return constraint("closer_sweep", rows, 0.0, math.inf, PATH, params, phase="released")
