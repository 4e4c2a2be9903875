"""Grasp terms: the arm mount's reach to the handle and the planar arm model.

- the paper's manipulation penalty (eq. 6, a cost) or, with the phases of the robust
  formulation, a hard reach annulus at the knots of the manipulation phase;
- the contact side (phases): while the handle is held, the arm mount stays
  ``CONTACT_SIDE_MARGIN`` in front of the held face's plane (behind it, the arm would hold the
  handle through the panel);
- the planar arm model (``[robot] arm_radius > 0``) while the handle is held: the segment
  mount -> wrist keeps the link radius off both jambs, the arm stays within
  ``ARM_FACE_ANGLE`` of the grasped face's normal, and the wrist-1 disc (``WRIST_OFFSET``,
  ``WRIST_RADIUS``: where the UR10 holds its wrist-1 link, beside the line from the grip to the
  mount) keeps off the walls and the jambs' end faces.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import casadi as ca

from ..formulation import (
    PUSH_EDGE_MARGIN,
    PUSH_NEAREST,
    REACH_MARGIN,
    WRIST_OFFSET,
    WRIST_RADIUS,
    Formulation,
    Weights,
)
from .base import (
    EVERY,
    FIRST,
    PATH,
    STEPS,
    Param,
    SceneData,
    Stage,
    Term,
    body_point,
    constraint,
    cost,
)
from .clearance import FACES, HINGE, WALLS
from .equations import door_clearance, manipulation_penalty

ARM_FACE_ANGLE = math.radians(70.0)  # [rad] largest angle of the arm to the grasped face's
# normal: a shallower arm lays the forearm and fingers on the panel
CONTACT_SIDE_MARGIN = 0.05  # [m] least distance of the arm mount in front of the held face's
# plane (the verifier allows 0)
ARM_MARGIN = 0.02  # [m] the arm model's clearance to the jambs beyond its link radius
WRIST_MARGIN = 0.01  # [m] the wrist-1 disc's clearance beyond its radius (with the disc also
# kept off the panel, the arm's 2 cm left the Husky's 0.915 m push, handle 7.5 cm from the
# latch edge, on the edge of feasible: IPOPT called it infeasible from the thorough guess)
ARM_HAND_LENGTH = 0.2  # [m] grip point to wrist: the arm segment kept off the jambs ends at the
# wrist (a handle 6 cm from the panel's edge takes the hand itself past the latch-side jamb)

HANDLE = (
    HINGE,
    Param("arm_mount", 2, lambda d: d.scene.robot.arm_mount),  # base frame; reach is from it
)  # the contact's point along the panel, its face and offset are the knot's (Stage.contact)


def _reach_band(d: SceneData) -> tuple[float, float]:
    """(lo^2, hi^2) of the hard annulus, REACH_MARGIN inside [r_min, r_max] [m^2]."""
    robot = d.scene.robot
    margin = min(REACH_MARGIN, 0.25 * (robot.r_max - robot.r_min))
    return (robot.r_min + margin) ** 2, (robot.r_max - margin) ** 2


REACH_BAND = (
    Param("reach_mid", 1, lambda d: 0.5 * sum(_reach_band(d))),  # (lo^2 + hi^2) / 2 [m^2]
    Param("reach_inv_half", 1, lambda d: 2.0 / (_reach_band(d)[1] - _reach_band(d)[0])),
)
REACH_LIMITS = Param("reach_limits", 2, lambda d: [d.scene.robot.r_min, d.scene.robot.r_max])
ARM = (
    Param("arm_clearance", 1, lambda d: d.scene.robot.arm_radius + ARM_MARGIN),  # [m]
    Param("arm_cos_max", 1, lambda d: math.cos(ARM_FACE_ANGLE)),  # largest arm-to-normal angle
)


def handle_of(s: Stage, xp: ca.SX, p) -> ca.SX:
    """The knot's contact point on the panel's mid-line at the door angle of ``xp`` (paper eq. 3:
    the handle) [m]."""
    return p["hinge"] + s.contact["distance"] * ca.vertcat(ca.cos(xp[3]), ca.sin(xp[3]))


def handle_d_sq(s: Stage, xp: ca.SX, p) -> ca.SX:
    """Arm mount to the contact point, squared (paper eq. 4 with the mount for the base
    centre) [m^2]."""
    diff = body_point(xp, p["arm_mount"]) - handle_of(s, xp, p)
    return ca.dot(diff, diff)


def _reach(s: Stage, p) -> ca.SX:
    """The mount-to-contact distance squared, scaled so the annulus is [-1, 1]."""
    return (handle_d_sq(s, s.xp, p) - p["reach_mid"]) * p["reach_inv_half"]


REACH = constraint("reach", _reach, -1.0, 1.0, EVERY, (*HANDLE, *REACH_BAND), phase="manipulate")


def _reach_mid(s: Stage, p) -> ca.SX:
    """The scaled reach at the interval's midpoint, on the steps in which the door moves."""
    return s.moving * (handle_d_sq(s, s.midpoint, p) - p["reach_mid"]) * p["reach_inv_half"]


# the reach also at every interval's midpoint (the midpoint attempt of a contact switch): the
# distance dipped 3-7 mm below r_min between two knots of the second contact on 4 of 54 forced
# switches of bench --simulate --seed 0 (the knots keep REACH_MARGIN, 1 cm)
REACH_MID = constraint("reach_mid", _reach_mid, -1.0, 1.0, STEPS, (*HANDLE, *REACH_BAND))


def manipulation(form: Formulation) -> Term:
    """The paper's C_manip (eq. 6) weighted by w_m, on every step."""

    def penalty(s: Stage, p) -> ca.SX:
        lim = p["reach_limits"]
        return form.weights.manipulation * manipulation_penalty(
            handle_d_sq(s, s.xp, p), s.model.door_rate(s.uk), lim[0], lim[1], form.penalty_smoothing
        )

    return cost("manipulation", penalty, STEPS, (*HANDLE, REACH_LIMITS))


KNOT, MIDPOINT = "knot", "midpoint"  # where in a stage the arm is placed: at its knot, or at
# the state half a step on (the rows of the midpoint attempt, as clearance_mid for the base)


def _state(s: Stage, at: str) -> ca.SX:
    """The physical state of the stage's knot or of its interval's midpoint."""
    return s.xp if at == KNOT else s.midpoint


def _arm(s: Stage, p, at: str = KNOT) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """(face normal, mount, mount - grip point, wrist) of the planar arm, once per stage."""

    def build() -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
        xp = _state(s, at)
        c = s.contact
        normal = c["face_sign"] * ca.vertcat(-ca.sin(xp[3]), ca.cos(xp[3]))
        m, h = body_point(xp, p["arm_mount"]), handle_of(s, xp, p) + c["offset"] * normal
        d = m - h
        wrist = h + ARM_HAND_LENGTH * d / ca.sqrt(ca.dot(d, d) + 1e-6)
        return normal, m, d, wrist

    return s.shared(("arm", at), build)


def _wrist_point(s: Stage, p, at: str = KNOT) -> ca.SX:
    """The wrist-1 centre of the planar arm [m]."""
    _, m, d, _ = _arm(s, p, at)
    u = d / ca.sqrt(ca.dot(d, d) + 1e-6)  # grip point -> mount
    left = ca.vertcat(-u[1], u[0])
    return m - d + WRIST_OFFSET[0] * u + WRIST_OFFSET[1] * left


def _wrist_gaps(s: Stage, p, at: str = KNOT) -> ca.SX:
    """Clearance of the wrist-1 disc to the walls (mid-lines, half a wall's thickness more) and
    the jambs' end faces [m^2]. Not to the panel's face: the held panel's face is the arm cone's
    (``arm_side``) and the IK's; a disc kept off it made 5 of the 51 Husky pushes of the planning
    benchmark infeasible (the arm almost along the panel at the end of a push) that pass in
    physics."""
    w, r = _wrist_point(s, p, at), p["wrist_clearance"]
    rows = []
    for i in range(2):
        rows.append(door_clearance(w, p[f"wall{i}_a"], p[f"wall{i}_b"], r + p["wall_half"]))
        rows.append(door_clearance(w, p[f"jamb{i}_a"], p[f"jamb{i}_b"], r))
    return ca.vertcat(*rows)


def _arm_gaps(s: Stage, p, at: str = KNOT) -> ca.SX:
    """Clearance of the segment mount -> wrist to the corners of both jambs (the ends of their
    end faces: a segment that crosses a face passes within half the wall's thickness of one of
    its corners) [m^2]."""
    _, m, _, wrist = _arm(s, p, at)
    corners = [p[f"jamb{i}_{end}"] for i in range(2) for end in "ab"]
    return ca.vertcat(*[door_clearance(c, m, wrist, p["arm_clearance"]) for c in corners])


def _arm_side(s: Stage, p) -> ca.SX:
    """The arm's angle to the grasped face's normal, as n.d - cos_max |d| [m]."""
    normal, _, d, _ = _arm(s, p)
    return ca.dot(normal, d) - p["arm_cos_max"] * ca.sqrt(ca.dot(d, d) + 1e-6)


def _contact_side(s: Stage, p) -> ca.SX:
    """How far the arm mount is in front of the held face's plane, less the margin [m]."""
    normal, m, _, _ = _arm(s, p)
    return ca.dot(normal, m - p["hinge"]) - CONTACT_SIDE_MARGIN


_ARM_PARAMS = (*HANDLE, *FACES, *ARM)
ARM_CLEARANCE = constraint(
    "arm_clearance", _arm_gaps, 0.0, math.inf, PATH, _ARM_PARAMS, phase="manipulate"
)
ARM_SIDE = constraint("arm_side", _arm_side, 0.0, math.inf, PATH, _ARM_PARAMS, phase="manipulate")
WRIST = (
    Param("wrist_clearance", 1, lambda d: WRIST_RADIUS + WRIST_MARGIN),  # [m]
    Param("wall_half", 1, lambda d: 0.5 * d.scene.wall_thickness),  # [m]
)
WRIST_CLEARANCE = constraint(
    "wrist_clearance",
    _wrist_gaps,
    0.0,
    math.inf,
    PATH,
    (*_ARM_PARAMS, *WALLS, *WRIST),
    phase="manipulate",
)
CONTACT_SIDE = constraint(
    "contact_side", _contact_side, 0.0, math.inf, PATH, _ARM_PARAMS, phase="manipulate"
)


def _push_only(s: Stage, p) -> ca.SX:
    """A push moves the door only away from the pusher: the pushed face's normal times the
    door's rate, on the steps of a push (the face moves along -normal) [-, u scaled]."""
    return s.moving * s.contact["push"] * s.contact["face_sign"] * s.u[s.model.nu - 1]


PUSH_ONLY = constraint("push_only", _push_only, -math.inf, 0.0, STEPS)


def _on_moving_steps(gaps: Callable[[Stage, Any, str], ca.SX]) -> Callable[[Stage, Any], ca.SX]:
    """``gaps`` at the interval's midpoint, on the steps in which the door moves (held)."""
    return lambda s, p: s.moving * gaps(s, p, MIDPOINT)


# the arm's clearance rows also at every interval's midpoint (the midpoint attempt): with 50
# knots the wrist-1 disc swept up to 7 cm into a wall between two knots on 6 of the 98 arm
# pushes of the planning benchmark
ARM_CLEARANCE_MID = constraint(
    "arm_clearance_mid", _on_moving_steps(_arm_gaps), 0.0, math.inf, STEPS, _ARM_PARAMS
)
WRIST_CLEARANCE_MID = constraint(
    "wrist_clearance_mid",
    _on_moving_steps(_wrist_gaps),
    0.0,
    math.inf,
    STEPS,
    (*_ARM_PARAMS, *WALLS, *WRIST),
)


def push_span(scene) -> tuple[float, float]:
    """(nearest, span) [m] of a push's free point from the hinge: from PUSH_NEAREST of the
    panel's width to PUSH_EDGE_MARGIN short of its free edge (the point is nearest + span *
    s_push, s_push in [0, 1] a constant state)."""
    width = scene.door.width
    lo = PUSH_NEAREST * width
    return lo, max(width - PUSH_EDGE_MARGIN - lo, 0.0)


def _push_preferred(d: SceneData, weight: float) -> list[float]:
    """(weight * span^2, the handle's distance in s_push): the cost of s_push's distance
    from the handle's, in the scaled variable."""
    lo, span = push_span(d.scene)
    if span <= 0.0:
        return [0.0, 0.0]
    return [weight * span**2, (d.scene.door.handle_distance - lo) / span]


def push_point(weights: Weights) -> Term:
    """A push's free point costs ``weights.push_point`` per m^2 away from the handle's
    distance (where a person would push, and where doorway's hand is measured to push well:
    docs/formulation.md, "Contact switch")."""
    prm = Param("push_preferred", 2, lambda d: _push_preferred(d, weights.push_point))

    def miss(s: Stage, p) -> ca.SX:
        v = p["push_preferred"]
        return v[0] * (s.push_state - v[1]) ** 2

    return cost("push_point", miss, [FIRST], (prm,))
