"""Independent check of a plan against its scene: the verdict on whether a plan is "solved".

The verifier does not use the planner's code path (no CasADi, no planner modules, not even the
shared numpy geometry): it recomputes walls, handle and swing from the raw scene fields,
re-derives the base motion between knots from the controls (exact arcs under constant body
velocities), samples it on a fine grid and measures clearance, reach, limits and consistency with
its own numpy code. Only the parsed Scene and Plan records are shared.

Every check reports its worst value even when it passes, so a report doubles as a plan summary.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .contacts import Contact, single_grasp
from .plan import CONTROL_NAMES, STATE_NAMES, Plan
from .scene import Scene

Array = NDArray[np.float64]
Metric = float | int | None  # a summary number in VerificationReport.metrics

# ---- tolerances ------------------------------------------------------------------------------
MIN_SUBSTEPS = 10  # [-] fewest fine-grid sub-steps per knot interval that verify() samples
MAX_SAMPLE_INTERVAL = 0.02  # [s] longest fine-grid sub-step verify() samples: a plan of long
# knot intervals gets more sub-steps (the same count on every interval, from the longest), so
# the check keeps the density 10 sub-steps of 0.2 s gave (the examples at 100 or 120 knots)
MAX_FINE_SAMPLES = 1_000_000  # [-] cap of N * sub-steps so chosen (never below MIN_SUBSTEPS)
TIME_ORIGIN_TOL = 1e-9  # [s] allowed |t[0]|
START_POSITION_TOL = 1e-3  # [m] knot 0 position vs the scene's start position
START_HEADING_TOL = 1e-3  # [rad] knot 0 heading vs the start heading, modulo 2 pi
START_DOOR_TOL = 1e-3  # [rad] theta_door[0] vs door.closed_angle
GOAL_TOL = 0.10  # [m] final base position vs the goal position
DOOR_OPEN_FRACTION = 0.9  # [-] least final opening, as a fraction of the signed swing
DOOR_RANGE_TOL = 1e-3  # [rad] allowed excursion of the door angle outside its swing
CLEARANCE_TOL = 0.002  # [m] allowed overlap of the base disc (no safety margin) with anything
DOOR_MOVING_TOL = 1e-6  # [rad] |d theta_door| (or [rad/s] |omega_door|) above which k moves
UNREACHED_DOOR_MOTION_TOL = 1e-4  # [rad] total door motion allowed over intervals out of reach
REACH_TOL = 1e-3  # [m] allowed base-centre-to-handle distance outside [r_min, r_max]
RATE_REL_TOL = 1e-6  # [-] relative slack on speed / turn-rate / door-rate limits
RATE_ABS_TOL = 1e-5  # [m/s or rad/s] absolute slack on the same limits (solver tolerance)
KNOT_DRIFT_TOL = 1e-5  # [m or rad] per-interval knot motion ignored when rates come from knots
KINEMATIC_TOL = 0.005  # [m] knot k+1 position vs the exact motion from knot k
HEADING_DEFECT_TOL = 1e-3  # [rad] knot k+1 heading vs theta_base[k] + omega_base * dt
DOOR_DEFECT_TOL = 1e-3  # [rad] knot k+1 door angle vs theta_door[k] + omega_door * dt
SIDE_SLIP_TOL = 0.005  # [m] unicycle chord offset sideways from the interval's mean heading
BOUNDS_TOL = 1e-3  # [m] allowed excursion of the base (polygon or disc) outside scene.bounds
ARM_HAND_LENGTH = 0.2  # [m] the arm checked against the jambs ends this far before the grip
CONTACT_DISTANCE_TOL = 0.01  # [m] a contact's distance from the hinge: a grasp's against the
# handle's, any contact's against the panel's width
CONTACT_SIDE_TOL = 0.0  # [m] least distance of the arm mount in front of the contacted face
# the wrist-1 disc of the planar UR10 while it holds a handle: its centre this far from the grip
# point back along the line to the mount and to that line's left, and its radius [m]. The link
# reaches 0.175 m left of that line (median over a hold in the simulator), at most 0.19 m; the
# disc checked here reaches 0.18 m (the planner keeps a 0.07 m disc and 1 cm more).
WRIST_1_CENTRE = (0.25, 0.12)
WRIST_1_RADIUS = 0.06
ARM_FACE_MAX_ANGLE_DEG = 75.0  # [deg] largest angle of the arm (mount -> handle)
# to the grasped face's normal while the door moves (the planner keeps 70 deg at its knots)


@dataclass(frozen=True)
class Check:
    """Outcome of one named check: the worst value found and the bound it is compared to."""

    name: str
    ok: bool
    worst: float  # worst value found, in `unit`
    limit: float  # the bound `worst` is compared to, in `unit`
    unit: str  # "m", "rad", "rad/s", "m/s", "s", "fraction"
    time_s: float | None  # [s] plan time of the worst value (None if not applicable)
    detail: str  # one human sentence

    def to_dict(self) -> dict[str, Any]:
        return {
            "ok": self.ok,
            "worst": _json_float(self.worst),
            "limit": _json_float(self.limit),
            "unit": self.unit,
            "time_s": _json_float(self.time_s),
            "detail": self.detail,
        }


@dataclass(frozen=True)
class VerificationReport:
    """All checks of one plan; ``ok`` when every check passes."""

    checks: tuple[Check, ...]
    metrics: dict[str, Metric] = field(default_factory=dict)  # flat summary numbers

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)

    @property
    def failed(self) -> tuple[Check, ...]:
        return tuple(c for c in self.checks if not c.ok)

    def check(self, name: str) -> Check:
        """The check called ``name`` (KeyError if there is none)."""
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(f"no check named {name!r}; have {', '.join(c.name for c in self.checks)}")

    def failure_reason(self) -> str:
        """The empty string if ok, else "<check name>: <detail>" of the first failing check."""
        bad = self.failed
        return f"{bad[0].name}: {bad[0].detail}" if bad else ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary: ok, flat metrics, and every check by name (non-finite -> None)."""
        out: dict[str, Any] = {"ok": self.ok}
        out.update({k: _json_float(v) for k, v in self.metrics.items()})
        out["checks"] = {c.name: c.to_dict() for c in self.checks}
        return out


# ---- geometry, written here again on purpose (the planner has its own) ------------------------


def _segment_distance(p: Array, a: Array, b: Array) -> Array:
    """Distance from points p (..., 2) to segments [a, b] (broadcast, (..., 2)) [m]."""
    d = b - a
    w = p - a
    den = np.maximum(np.sum(d * d, axis=-1), 1e-300)
    t = np.clip(np.sum(w * d, axis=-1) / den, 0.0, 1.0)
    return np.linalg.norm(w - t[..., None] * d, axis=-1)


def _wrap(a: float) -> float:
    """Angle wrapped to [-pi, pi) [rad]."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _door_geometry(scene: Scene) -> dict[str, Any]:
    """Hinge, closed direction e, wall normal n and wall segments from the raw door fields."""
    door = scene.door
    hinge = np.array(door.hinge, dtype=float)
    e = np.array([math.cos(door.closed_angle), math.sin(door.closed_angle)])
    n = np.array([-e[1], e[0]])
    far = hinge + door.width * e
    walls = [(hinge - scene.wall_extent * e, hinge), (far, far + scene.wall_extent * e)]
    lo = min(door.closed_angle, door.closed_angle + door.swing)
    hi = max(door.closed_angle, door.closed_angle + door.swing)
    return {"hinge": hinge, "e": e, "n": n, "walls": walls, "range": (lo, hi)}


def _handle(scene: Scene, angle: Array, along: Array | float | None = None) -> Array:
    """Handle positions (..., 2) for panel angles ``angle`` [m]; with ``along``, the points
    that far from the hinge on the panel's mid-line instead (a contact's) [m]."""
    door = scene.door
    angle = np.asarray(angle, dtype=float)
    along = door.handle_distance if along is None else np.asarray(along, dtype=float)[..., None]
    return np.asarray(door.hinge, dtype=float) + along * np.stack(
        [np.cos(angle), np.sin(angle)], axis=-1
    )


def _outline(scene: Scene, x: Array, y: Array, heading: Array) -> Array | None:
    """World vertices (S, n, 2) of the footprint polygon at each sample; None for a disc base."""
    fp = scene.robot.footprint
    if fp is None:
        return None
    local = np.asarray(fp, dtype=float)  # (n, 2), base frame, counter-clockwise
    c, s = np.cos(heading)[:, None], np.sin(heading)[:, None]
    wx = x[:, None] + c * local[None, :, 0] - s * local[None, :, 1]
    wy = y[:, None] + s * local[None, :, 0] + c * local[None, :, 1]
    return np.stack([wx, wy], axis=-1)


def _body_point(scene_point: tuple[float, float], x: Array, y: Array, heading: Array) -> Array:
    """World positions (S, 2) of a base-frame point at each sample [m]."""
    px, py = scene_point
    c, s = np.cos(heading), np.sin(heading)
    return np.column_stack([x + c * px - s * py, y + s * px + c * py])


def _polygon_segment_signed(poly: Array, a: Array, b: Array) -> Array:
    """Signed distance (S,) from convex CCW polygons (S, n, 2) to segments [a, b] ((S|1, 2)):
    the distance when apart, minus the penetration depth (separating axes) when they overlap.
    (A segment is a two-vertex polygon for :func:`_convex_signed`.)"""
    a = np.broadcast_to(np.asarray(a, dtype=float), (poly.shape[0], 2))
    b = np.broadcast_to(np.asarray(b, dtype=float), (poly.shape[0], 2))
    return _convex_signed(poly, np.stack([a, b], axis=1))


def _slab(a: Array, b: Array, half: float) -> Array:
    """Corners (S|1, 4, 2), counter-clockwise, of the rectangles [a, b] +- ``half`` across [m]."""
    a, b = np.atleast_2d(np.asarray(a, dtype=float)), np.atleast_2d(np.asarray(b, dtype=float))
    d = b - a
    n = np.stack([-d[:, 1], d[:, 0]], axis=-1) / np.linalg.norm(d, axis=-1, keepdims=True)
    return np.stack([a - half * n, b - half * n, b + half * n, a + half * n], axis=1)


def _point_slab_signed(p: Array, a: Array, b: Array, half: float) -> Array:
    """Signed distance (S,) of points p (S, 2) to the rectangles [a, b] +- ``half`` [m]:
    the distance outside, minus the depth inside."""
    a, b = np.broadcast_to(a, p.shape), np.broadcast_to(b, p.shape)
    d = b - a
    length = np.linalg.norm(d, axis=-1)
    e = d / length[:, None]
    w = p - a
    u = np.sum(w * e, axis=-1) - 0.5 * length  # along, from the middle
    v = w[:, 0] * -e[:, 1] + w[:, 1] * e[:, 0]  # across
    du, dv = np.abs(u) - 0.5 * length, np.abs(v) - half
    outside = np.hypot(np.maximum(du, 0.0), np.maximum(dv, 0.0))
    return np.where((du > 0.0) | (dv > 0.0), outside, np.maximum(du, dv))


def _convex_signed(poly: Array, other: Array) -> Array:
    """Signed distance (S,) between convex CCW polygons (S, n, 2) and (S|1, m, 2) (``other``
    may be a segment, m = 2, or a point, its two vertices equal): the distance when apart,
    minus the penetration depth (separating axes) when not."""
    other = np.broadcast_to(other, (poly.shape[0], *other.shape[1:]))
    axes, lengths = [], []
    for shape in (poly, other):
        e = np.roll(shape, -1, axis=1) - shape
        nrm = np.stack([e[..., 1], -e[..., 0]], axis=-1)
        length = np.linalg.norm(nrm, axis=-1, keepdims=True)
        axes.append(nrm / np.maximum(length, 1e-300))
        lengths.append(length[..., 0])
    ax = np.concatenate(axes, axis=1)  # (S, n + m, 2)
    pp = np.einsum("sad,svd->sav", ax, poly)
    po = np.einsum("sad,svd->sav", ax, other)
    gap = np.maximum(po.min(-1) - pp.max(-1), pp.min(-1) - po.max(-1))
    # an edge of no length (a point's) has no normal: its zero "axis" would read as a gap of 0
    # and hide the depth of a point inside the polygon
    gap = np.where(np.concatenate(lengths, axis=1) > 0.0, gap, -np.inf).max(axis=1)
    apart = np.minimum(
        _vertex_edge_distance(poly, other).min(axis=1),
        _vertex_edge_distance(other, poly).min(axis=1),
    )
    return np.where(gap > 0.0, apart, gap)


def _vertex_edge_distance(points: Array, shape: Array) -> Array:
    """(S, n) distance of each vertex of ``points`` (S, n, 2) to the boundary of ``shape``."""
    a = shape[:, None, :, :]
    b = np.roll(shape, -1, axis=1)[:, None, :, :]
    return _segment_distance(points[:, :, None, :], a, b).min(axis=-1)


def _base_clearance(
    scene: Scene, pose: tuple[Array, Array, Array], a: Array, b: Array, half: float = 0.0
) -> Array:
    """Signed clearance (S,) of the base (disc or polygon, no margin) to segments [a, b] [m],
    or with ``half`` > 0 to the slabs [a, b] +- half across (a wall, the door panel)."""
    x, y, heading = pose
    poly = _outline(scene, x, y, heading)
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if poly is None:
        centre = np.column_stack([x, y])
        radius = float(scene.robot.radius or 0.0)
        if half > 0.0:
            return _point_slab_signed(centre, a, b, half) - radius
        return _segment_distance(centre, a, b) - radius
    if half > 0.0:
        return _convex_signed(poly, _slab(a, b, half))
    return _polygon_segment_signed(poly, a, b)


# ---- motion between knots --------------------------------------------------------------------


def arc_displacement(
    theta0: Array, omega: Array, v_forward: Array, v_lateral: Array, tau: Array
) -> tuple[Array, Array]:
    """World displacement after ``tau`` [s] at constant body velocity and turn rate (broadcasts).

    p(tau) - p(0) = tau * sinc(omega*tau/2) * R(theta0 + omega*tau/2) @ [v_forward, v_lateral].
    """
    half = 0.5 * np.asarray(omega, dtype=float) * tau  # [rad]
    scale = tau * np.sinc(half / np.pi)  # [s]; np.sinc(x) = sin(pi x)/(pi x), 1 at 0
    mid = theta0 + half  # [rad] chord direction in the body frame's x
    c, s = np.cos(mid), np.sin(mid)
    return scale * (c * v_forward - s * v_lateral), scale * (s * v_forward + c * v_lateral)


def predicted_knots(plan: Plan) -> tuple[Array, Array, Array, Array]:
    """Knots 1..N as the controls of intervals 0..N-1 produce them from knots 0..N-1."""
    _require_consistent(plan)
    dt = np.diff(plan.t)
    vf, vl = plan.body_velocity
    om = plan.controls["omega_base"]
    th0 = plan.theta_base[:-1]
    dx, dy = arc_displacement(th0, om, vf, vl, dt)
    return (
        plan.x[:-1] + dx,
        plan.y[:-1] + dy,
        th0 + om * dt,
        plan.theta_door[:-1] + plan.controls["omega_door"] * dt,
    )


def interpolate(
    plan: Plan, substeps: int = MIN_SUBSTEPS
) -> tuple[Array, Array, Array, Array, Array]:
    """Fine grid ``(t, x, y, theta_base, theta_door)``, N*substeps + 1 points.

    Interval k contributes tau = j*dt_k/substeps for j = 0..substeps-1, moving exactly under the
    controls from knot k; the door angle is linear between its knots. The grid ends with the last
    knot, so ``out[i][::substeps]`` are the plan's knots.
    """
    _require_consistent(plan)
    if int(substeps) < 1:
        raise ValueError(f"substeps = {substeps!r} must be >= 1")
    frac = np.arange(int(substeps)) / int(substeps)  # [-] (S,) fraction of each interval
    dt = np.diff(plan.t)[:, None]  # [s] (N, 1)
    tau = dt * frac  # [s] (N, S)
    vf, vl = plan.body_velocity
    om = plan.controls["omega_base"][:, None]
    th0 = plan.theta_base[:-1, None]
    dx, dy = arc_displacement(th0, om, vf[:, None], vl[:, None], tau)
    door0 = plan.theta_door[:-1, None]
    door = door0 + (plan.theta_door[1:, None] - door0) * frac

    def join(inner: Array, last: float) -> Array:
        return np.append(inner.ravel(), last)

    return (
        join(plan.t[:-1, None] + tau, plan.t[-1]),
        join(plan.x[:-1, None] + dx, plan.x[-1]),
        join(plan.y[:-1, None] + dy, plan.y[-1]),
        join(th0 + om * tau, plan.theta_base[-1]),
        join(door, plan.theta_door[-1]),
    )


# ---- the verifier ----------------------------------------------------------------------------


def verify(
    scene: Scene, plan: Plan, substeps: int = MIN_SUBSTEPS, *, door_start: float | None = None
) -> VerificationReport:
    """Check ``plan`` against ``scene`` on a fine grid of :func:`fine_substeps` sub-steps per
    interval (at least ``substeps`` and :data:`MIN_SUBSTEPS`, none longer than 0.02 s).
    ``door_start`` [rad]: the door's angle at knot 0 (a replan from a part-open door; None:
    closed).

    Raises ValueError only for a structurally broken plan (array lengths, missing controls);
    every other defect, NaN included, is reported as a failing check.
    """
    _require_consistent(plan)
    substeps = fine_substeps(plan, substeps)
    results = [
        check_time(plan),
        check_start_pose(scene, plan, door_start),
        check_goal(scene, plan),
        check_door_opened(scene, plan),
        check_door_range(scene, plan),
        check_clearance(scene, plan, substeps),
        check_reach(scene, plan, substeps),
        check_arm(scene, plan, substeps),
        check_contact(scene, plan, substeps),
        *check_rate_limits(scene, plan),
        check_kinematics(scene, plan),
        check_side_slip(scene, plan),
        check_bounds(scene, plan, substeps),
        check_doorway(scene, plan, substeps),
        check_panel_sweep(scene, plan, substeps),
        check_closer(scene, plan, substeps),
    ]
    metrics: dict[str, Metric] = {"fine_substeps": substeps}  # per interval, as sampled
    for _, m in results:
        metrics.update(m)
    return VerificationReport(tuple(c for c, _ in results), metrics)


def fine_substeps(plan: Plan, substeps: int = MIN_SUBSTEPS) -> int:
    """Sub-steps per knot interval of :func:`verify`'s fine grid, the same on every interval:
    at least ``substeps`` and :data:`MIN_SUBSTEPS`, and enough that no sub-step of the longest
    interval is longer than :data:`MAX_SAMPLE_INTERVAL` - that part capped so that the grid has
    at most :data:`MAX_FINE_SAMPLES` samples (N times the sub-steps)."""
    dt = np.diff(np.asarray(plan.t, dtype=float))
    cap = max(MIN_SUBSTEPS, MAX_FINE_SAMPLES // max(dt.size, 1))
    longest = float(np.max(dt)) if dt.size and np.all(np.isfinite(dt)) else 0.0
    needed = math.ceil(min(longest / MAX_SAMPLE_INTERVAL, cap) - 1e-9) if longest > 0.0 else 0
    return max(int(substeps), MIN_SUBSTEPS, needed)


Result = tuple[Check, dict[str, Metric]]


def check_time(plan: Plan) -> Result:
    """t finite, strictly increasing, starting at 0; worst = shortest interval [s]."""
    t = plan.t
    dt = np.diff(t)
    k = _worst_index(dt, largest=False)
    min_dt = float(dt[k])
    bad_t = np.flatnonzero(~np.isfinite(t))
    if bad_t.size:
        detail = f"t[{bad_t[0]}] = {t[bad_t[0]]} is not finite"
    elif not min_dt > 0.0:
        detail = f"t[{k + 1}] = {t[k + 1]:.6g} s does not come after t[{k}] = {t[k]:.6g} s"
    elif abs(t[0]) > TIME_ORIGIN_TOL:
        detail = f"t[0] = {t[0]:.6g} s, must be 0"
    else:
        detail = (
            f"{plan.n_steps} intervals over {t[-1]:.2f} s, shortest {min_dt:.4g} s "
            f"(t[{k}] to t[{k + 1}])"
        )
    ok = not bad_t.size and min_dt > 0.0 and abs(t[0]) <= TIME_ORIGIN_TOL
    check = Check("time", bool(ok), min_dt, 0.0, "s", _time(t[k]), detail)
    return check, {"duration_s": float(t[-1] - t[0]), "min_dt_s": min_dt}


def check_start_pose(scene: Scene, plan: Plan, door_start: float | None = None) -> Result:
    """Knot 0 is the scene's start pose, with the door closed (or at ``door_start`` [rad]);
    worst = position error [m]."""
    start, door = scene.start, scene.door
    pos = math.hypot(plan.x[0] - start.x, plan.y[0] - start.y)
    heading = abs(_wrap(float(plan.theta_base[0] - start.heading)))
    expected = door.closed_angle if door_start is None else door_start
    door_err = abs(float(plan.theta_door[0] - expected))
    problems = []
    if not pos <= START_POSITION_TOL:
        problems.append(
            f"position is {pos:.4g} m from the start (allowed {START_POSITION_TOL:g} m)"
        )
    if not heading <= START_HEADING_TOL:
        problems.append(
            f"heading is {heading:.4g} rad from the start heading "
            f"(allowed {START_HEADING_TOL:g} rad)"
        )
    if not door_err <= START_DOOR_TOL:
        problems.append(
            f"door angle is {door_err:.4g} rad from "
            f"{'closed' if door_start is None else 'its start'} (allowed {START_DOOR_TOL:g} rad)"
        )
    if problems:
        detail = "knot 0 " + "; ".join(problems)
    else:
        detail = (
            f"knot 0 is the start pose (off by {pos:.2g} m, heading {heading:.2g} rad, "
            f"door {door_err:.2g} rad)"
        )
    check = Check(
        "start_pose", not problems, pos, START_POSITION_TOL, "m", _time(plan.t[0]), detail
    )
    return check, {
        "start_position_error_m": pos,
        "start_heading_error_rad": heading,
        "start_door_error_rad": door_err,
    }


def check_goal(scene: Scene, plan: Plan) -> Result:
    """The final base position is within GOAL_TOL of the goal position (heading not checked)."""
    dist = math.hypot(plan.x[-1] - scene.goal.x, plan.y[-1] - scene.goal.y)
    ok = dist <= GOAL_TOL
    detail = (
        f"final base position is {dist:.3f} m from the goal at t = {plan.t[-1]:.2f} s "
        f"(allowed {GOAL_TOL:g} m)"
    )
    check = Check("goal", bool(ok), dist, GOAL_TOL, "m", _time(plan.t[-1]), detail)
    return check, {"goal_distance_m": dist}


def check_door_opened(scene: Scene, plan: Plan) -> Result:
    """The door ends at least DOOR_OPEN_FRACTION of its swing open; worst = that fraction."""
    door = scene.door
    frac = float((plan.theta_door[-1] - door.closed_angle) / door.swing) + 0.0  # no "-0.0"
    ok = frac >= DOOR_OPEN_FRACTION
    detail = (
        f"door ends {100.0 * frac:.1f}% open "
        f"(at least {100.0 * DOOR_OPEN_FRACTION:g}% of the swing required)"
    )
    wrong_way = frac * abs(door.swing) < -math.radians(1.0)  # not rounding: a real swing
    if wrong_way:  # it swung the other way: a plan of a door hinged or swinging otherwise
        detail = (
            f"door ends {math.degrees(abs(plan.theta_door[-1] - door.closed_angle)):.1f} deg "
            f"open the wrong way (the scene's door swings {math.degrees(door.swing):+.1f} deg): "
            "is this the plan of another scene?"
        )
    check = Check(
        "door_opened", bool(ok), frac, DOOR_OPEN_FRACTION, "fraction", _time(plan.t[-1]), detail
    )
    return check, {"final_door_fraction": frac}


def check_door_range(scene: Scene, plan: Plan) -> Result:
    """The door angle stays within its swing at every knot; worst = largest excursion [rad]."""
    lo, hi = _door_geometry(scene)["range"]
    th = plan.theta_door
    excursion = np.maximum(np.maximum(lo - th, th - hi), 0.0)
    k = _worst_index(excursion, largest=True)
    worst = float(excursion[k])
    ok = worst <= DOOR_RANGE_TOL
    if ok:
        detail = f"door angle stays within its swing [{lo:.4f}, {hi:.4f}] rad"
    else:
        detail = (
            f"door angle {th[k]:.4f} rad leaves its swing [{lo:.4f}, {hi:.4f}] rad by "
            f"{worst:.4g} rad at t = {plan.t[k]:.2f} s (allowed {DOOR_RANGE_TOL:g} rad)"
        )
    check = Check("door_range", bool(ok), worst, DOOR_RANGE_TOL, "rad", _time(plan.t[k]), detail)
    return check, {"max_door_range_violation_rad": worst}


def check_clearance(scene: Scene, plan: Plan, substeps: int = MIN_SUBSTEPS) -> Result:
    """Base disc or footprint polygon (no safety margin) vs door panel and walls (slabs of
    their ``thickness``) and obstacles on the fine grid [m] (signed: the distance, or minus
    the overlap depth).

    The grid is :func:`interpolate` plus each interval's own end point (which differs from the
    next knot by the kinematic defect).
    """
    t, x, y, heading, door_angle = _sample_points(plan, substeps)
    pose = (x, y, heading)
    door = scene.door
    hinge = np.asarray(door.hinge, dtype=float)
    edge = hinge + door.width * np.column_stack([np.cos(door_angle), np.sin(door_angle)])
    names = ["door panel", "wall"]
    walls, wall_half = _door_geometry(scene)["walls"], 0.5 * scene.wall_thickness
    clear = [
        _base_clearance(scene, pose, hinge, edge, 0.5 * door.thickness),
        np.minimum.reduce([_base_clearance(scene, pose, a, b, wall_half) for a, b in walls]),
    ]
    for i, o in enumerate(scene.obstacles):
        names.append(f"obstacles[{i}]")
        c = np.asarray(o.center, dtype=float)
        clear.append(_base_clearance(scene, pose, c, c) - o.radius)
    table = np.vstack(clear)  # (kinds, points)
    flat = _worst_index(table.ravel(), largest=False)
    kind, i = divmod(flat, table.shape[1])
    worst = float(table[kind, i])
    what = names[kind] if kind >= 2 else f"the {names[kind]}"
    ok = worst >= -CLEARANCE_TOL
    if not math.isfinite(worst):
        detail = f"base position or door angle is not finite at t = {t[i]:.2f} s"
    elif ok:
        detail = f"closest approach {worst:.3f} m, to {what} at t = {t[i]:.2f} s"
    else:
        detail = (
            f"base overlaps {what} by {-worst:.3f} m at t = {t[i]:.2f} s "
            f"(allowed {CLEARANCE_TOL:g} m)"
        )

    def kind_min(rows: list[Array]) -> float | None:
        return float(np.min(np.vstack(rows))) if rows else None

    check = Check("clearance", bool(ok), worst, -CLEARANCE_TOL, "m", _time(t[i]), detail)
    return check, {
        "min_clearance_m": worst,
        "min_clearance_door_m": kind_min(clear[:1]),
        "min_clearance_wall_m": kind_min(clear[1:2]),
        "min_clearance_obstacle_m": kind_min(clear[2:]),
    }


def check_reach(scene: Scene, plan: Plan, substeps: int = MIN_SUBSTEPS) -> Result:
    """While the door moves or is held, the handle is within [r_min, r_max] of the arm mount.

    Checked on the fine grid of every interval in which the door moves or that lies inside a
    contact of the schedule (both ends included), and
    the door's total motion over intervals with an end out of reach, however slow, is bounded.
    worst = largest distance outside the annulus [m].
    """
    robot = scene.robot
    step = np.abs(np.diff(plan.theta_door))
    moving = _door_moving(plan)

    mount = robot.arm_mount
    knot_handles = _handle(scene, plan.theta_door, _contact_faces(scene, plan, plan.t)[1])
    knot_mounts = _body_point(mount, plan.x, plan.y, plan.theta_base)
    knot_out = _outside_reach(scene, np.linalg.norm(knot_mounts - knot_handles, axis=-1))
    away = ~(knot_out <= REACH_TOL)
    unreached = float(np.sum(step[away[:-1] | away[1:]]))
    creep_ok = unreached <= UNREACHED_DOOR_MOTION_TOL
    metrics: dict[str, Metric] = {
        "moving_intervals": int(np.sum(moving)),
        "door_motion_out_of_reach_rad": unreached,
    }
    creep = (
        f"the door moves {unreached:.3g} rad in all while the handle is out of reach "
        f"(allowed {UNREACHED_DOOR_MOTION_TOL:g} rad)"
    )
    if not np.any(moving):
        detail = "the door never moves, so no grasp is needed" if creep_ok else creep
        metrics["max_reach_violation_m"] = 0.0
        return Check("reach", bool(creep_ok), 0.0, REACH_TOL, "m", None, detail), metrics

    t, x, y, heading, door = interpolate(plan, substeps)
    sel = _moving_samples(_door_held(plan), len(t), substeps)
    handles = _handle(scene, door[sel], _contact_faces(scene, plan, t[sel])[1])
    dist = np.linalg.norm(_body_point(mount, x[sel], y[sel], heading[sel]) - handles, axis=-1)
    off = _outside_reach(scene, dist)
    j = _worst_index(off, largest=True)
    worst, tj = float(off[j]), float(t[sel[j]])
    ok = worst <= REACH_TOL and creep_ok
    who = "the base centre" if mount == (0.0, 0.0) else "the arm mount"
    point = "handle" if all(c.mode == "grasp" for c in plan.contacts) else "contact point"
    where = f"{who} is {dist[j]:.3f} m from the {point} at t = {tj:.2f} s while it is held"
    if ok:
        detail = f"within reach [{robot.r_min:g}, {robot.r_max:g}] m; closest to its edge: {where}"
    elif worst <= REACH_TOL:
        detail = creep
    else:
        detail = (
            f"{where}, outside reach [{robot.r_min:g}, {robot.r_max:g}] m by {worst:.3f} m "
            f"(allowed {REACH_TOL:g} m)"
        )
    if not creep_ok and worst > REACH_TOL:
        detail += "; and " + creep
    metrics["max_reach_violation_m"] = worst
    return Check("reach", bool(ok), worst, REACH_TOL, "m", _time(tj), detail), metrics


def _outside_reach(scene: Scene, dist: Array) -> Array:
    """How far distances ``dist`` [m] from the arm mount lie outside the reach annulus
    [r_min, r_max] (0 inside, NaN stays NaN)."""
    robot = scene.robot
    return np.maximum(np.maximum(robot.r_min - dist, dist - robot.r_max), 0.0)


def check_contact(scene: Scene, plan: Plan, substeps: int = MIN_SUBSTEPS) -> Result:
    """The contact schedule (``plan.contacts``; without one, a start-side grasp from the door's
    first motion to its last) on the fine grid: a grasp holds a face that has a handle, at the
    handle; the door moves only during a contact; the contact point is within reach of the arm
    mount; the arm mount is on the side of the panel that the contacted face looks at (a mount
    behind the held face holds the handle through the panel); a push only pushes (the face
    moves away from the mount).

    worst = smallest distance of the arm mount in front of the contacted face's plane [m].
    """
    fault = _schedule_fault(scene, plan.contacts)
    if fault:
        return Check("contact", False, -math.inf, 0.0, "m", _time(fault[0]), fault[1]), {}
    moving = _door_moving(plan)
    if not np.any(moving):
        return Check("contact", True, math.inf, 0.0, "m", None, "the door never moves"), {}
    steps = np.flatnonzero(moving)
    window = (float(plan.t[steps[0]]), float(plan.t[steps[-1] + 1]))
    contacts = plan.contacts or single_grasp(window, scene.door.handle_distance)
    t, x, y, heading, door = interpolate(plan, substeps)
    sel = _moving_samples(_door_held(plan), len(t), substeps)
    t, door = t[sel], door[sel]
    which = np.full(sel.size, -1)
    for i, c in enumerate(contacts):
        which[(which < 0) & c.covers(t)] = i
    free = np.flatnonzero(which < 0)
    if free.size:
        tj = float(t[free[0]])
        detail = f"the door moves at t = {tj:.2f} s outside every contact of the schedule"
        return Check("contact", False, -math.inf, 0.0, "m", _time(tj), detail), {}
    mount = _body_point(scene.robot.arm_mount, x[sel], y[sel], heading[sel])
    faces = np.array([c.face_sign for c in contacts])[which] * _start_side(scene)
    normal = faces[:, None] * np.column_stack([-np.sin(door), np.cos(door)])
    hinge = _door_geometry(scene)["hinge"]
    front = np.sum(normal * (mount - hinge), axis=-1)
    j = _worst_index(front, largest=False)
    worst, tj = float(front[j]), float(t[j])
    metrics: dict[str, Metric] = {"min_contact_side_m": worst, "contacts": len(contacts)}

    def fail(at: float, detail: str) -> Result:
        return Check("contact", False, worst, CONTACT_SIDE_TOL, "m", _time(at), detail), metrics

    if worst < CONTACT_SIDE_TOL:
        name = contacts[which[j]].face.replace("_", "-")
        return fail(tj, f"at t = {tj:.2f} s the arm mount is {-worst:.3f} m behind the {name} "
                        f"face it holds (contact {which[j]}): the arm would reach through the "
                        "panel")  # fmt: skip
    # the contact point on the panel's mid-line, as the handle is for the planner and check_reach
    along = np.array([c.distance for c in contacts])[which][:, None]
    point = hinge + along * np.column_stack([np.cos(door), np.sin(door)])
    dist = np.linalg.norm(mount - point, axis=-1)
    r_min, r_max = scene.robot.r_min, scene.robot.r_max
    off = _outside_reach(scene, dist)
    k = _worst_index(off, largest=True)
    metrics["max_contact_reach_violation_m"] = float(off[k])
    if off[k] > REACH_TOL:
        return fail(float(t[k]), f"at t = {t[k]:.2f} s contact {which[k]}'s point is "
                                 f"{dist[k]:.3f} m from the arm mount, outside reach [{r_min:g}, "
                                 f"{r_max:g}] m")  # fmt: skip
    pushing = np.array([c.mode == "push" for c in contacts])[which]
    rate = plan.controls["omega_door"][np.minimum(sel // substeps, len(plan.t) - 2)]
    toward = pushing & (faces * rate > RATE_ABS_TOL)
    if np.any(toward):
        tk = float(t[np.flatnonzero(toward)[0]])
        return fail(tk, f"at t = {tk:.2f} s a push contact pulls the door (the face moves to "
                        "the mount)")  # fmt: skip
    detail = (
        f"{len(contacts)} contact(s); the arm mount stays in front of the held face "
        f"(closest {worst:.3f} m at t = {tj:.2f} s)"
    )
    return Check("contact", True, worst, CONTACT_SIDE_TOL, "m", _time(tj), detail), metrics


def _schedule_fault(scene: Scene, contacts: tuple[Contact, ...]) -> tuple[float, str] | None:
    """(time, why) of the first contact that cannot be made on this door: a point off the
    panel, a grasp of a face without a handle, or a grasp anywhere but at the handle."""
    door = scene.door
    for i, c in enumerate(contacts):
        face = c.face.replace("_", "-")
        if c.distance > door.width + CONTACT_DISTANCE_TOL:
            return c.t_start, (
                f"contact {i} touches the {face} face {c.distance:.3f} m from the hinge, past "
                f"the panel's free edge ([door] width = {door.width:g} m)"
            )
        if c.mode == "grasp" and not door.has_handle(c.face):
            return c.t_start, (
                f"contact {i} grasps the {face} face at t = {c.t_start:.2f} s, but the door has "
                f"a handle on its start side only ([door] handles = {door.handles!r}): that "
                "face can only be pushed"
            )
        if c.mode == "grasp" and abs(c.distance - door.handle_distance) > CONTACT_DISTANCE_TOL:
            return c.t_start, (
                f"contact {i} grasps the {face} face {c.distance:.3f} m from the hinge, but the "
                f"handle is {door.handle_distance:.3f} m from it ([door] handle_distance)"
            )
    return None


def _moving_samples(moving: Array, n_samples: int, substeps: int) -> Array:
    """Indices of the fine-grid samples inside, or ending, an interval in which the door moves."""
    n = moving.size
    i = np.arange(n_samples)
    here = moving[np.minimum(i // substeps, n - 1)]  # points inside (or starting) interval k
    ends = (i % substeps == 0) & (i > 0) & moving[np.clip(i // substeps - 1, 0, n - 1)]
    return np.flatnonzero(here | ends)


def _door_moving(plan: Plan) -> Array:
    """(N,) intervals in which the door moves (NaN counts as moving)."""
    step = np.abs(np.diff(plan.theta_door))
    rate = np.abs(plan.controls["omega_door"])
    return ~((step <= DOOR_MOVING_TOL) & (rate <= DOOR_MOVING_TOL))


def _door_held(plan: Plan) -> Array:
    """(N,) intervals in which the door moves or lies inside a contact of the schedule (a door
    with a closer is held still while the base leaves its sweep: reach and arm hold there too)."""
    held = _door_moving(plan)
    for c in plan.contacts:
        held |= (plan.t[:-1] >= c.t_start - 1e-9) & (plan.t[1:] <= c.t_end + 1e-9)
    return held


def check_arm(scene: Scene, plan: Plan, substeps: int = MIN_SUBSTEPS) -> Result:
    """The planar arm (segment arm mount -> contact point, ``arm_radius`` thick) while the door
    moves or is held (:func:`_door_held`), on the face of the schedule's contact at each
    sample: clear of both walls (slabs ``[wall] thickness`` thick) up to the wrist
    (ARM_HAND_LENGTH before the contact point), within ARM_FACE_MAX_ANGLE of the contacted
    face's normal (on that face's side: a shallower arm lays the forearm on the panel), and its
    wrist-1 disc (WRIST_1_CENTRE, WRIST_1_RADIUS) clear of the walls.

    worst = the smaller of the jamb and the wrist-1 clearance [m]; the angle is reported in the
    detail and metrics.
    """
    robot = scene.robot
    if robot.arm_radius <= 0.0:
        detail = "no arm model ([robot] arm_radius = 0)"
        return Check("arm", True, math.inf, -CLEARANCE_TOL, "m", None, detail), {}
    moving = _door_moving(plan)
    if not np.any(moving):
        detail = "the door never moves, so the arm never holds it"
        return Check("arm", True, math.inf, -CLEARANCE_TOL, "m", None, detail), {}
    t, x, y, heading, door = interpolate(plan, substeps)
    sel = _moving_samples(_door_held(plan), len(t), substeps)
    geo = _door_geometry(scene)
    face, along, offset = _contact_faces(scene, plan, t[sel])
    normal = face[:, None] * np.column_stack([-np.sin(door[sel]), np.cos(door[sel])])  # held face
    m = _body_point(robot.arm_mount, x[sel], y[sel], heading[sel])
    panel = np.column_stack([np.cos(door[sel]), np.sin(door[sel])])
    h = geo["hinge"] + along[:, None] * panel + offset[:, None] * normal  # grip (or push) point
    d = m - h
    wrist = h + ARM_HAND_LENGTH * d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
    half = 0.5 * scene.wall_thickness
    gaps = (
        np.minimum.reduce([_arm_wall_gap(m, wrist, a, b, half) for a, b in geo["walls"]])
        - robot.arm_radius
    )
    j = _worst_index(gaps, largest=False)
    worst_gap = float(gaps[j])
    ok = worst_gap >= -CLEARANCE_TOL
    detail = f"the arm keeps {worst_gap:.3f} m from the jambs (closest at t = {t[sel[j]]:.2f} s)"
    if not ok:
        detail = f"the arm passes {-worst_gap:.3f} m into a jamb at t = {t[sel[j]]:.2f} s"
    metrics: dict[str, Metric] = {"min_arm_jamb_clearance_m": worst_gap}
    t_worst = float(t[sel[j]])
    # push and pull doors alike: a shallower arm lays the forearm and fingers on the panel
    cosang = np.sum(normal * d, axis=-1) / np.maximum(np.linalg.norm(d, axis=-1), 1e-12)
    angle = np.degrees(np.arccos(np.clip(cosang, -1.0, 1.0)))
    k = _worst_index(angle, largest=True)
    metrics["max_arm_face_angle_deg"] = float(angle[k])
    if angle[k] > ARM_FACE_MAX_ANGLE_DEG and ok:
        ok = False
        t_worst = float(t[sel[k]])
        detail = (
            f"the arm is {angle[k]:.1f} deg from the contacted face's normal at "
            f"t = {t_worst:.2f} s (allowed {ARM_FACE_MAX_ANGLE_DEG:g} deg): it would lie "
            "along the panel"
        )
    elif ok:
        detail += f"; at most {angle[k]:.1f} deg from the contacted face's normal"
    wrist_gap = _wrist_1_gaps(scene, geo, m, h)
    i = _worst_index(wrist_gap, largest=False)
    metrics["min_wrist_clearance_m"] = float(wrist_gap[i])
    if ok and wrist_gap[i] < -CLEARANCE_TOL:
        ok, worst_gap, t_worst = False, float(wrist_gap[i]), float(t[sel[i]])
        detail = (
            f"the arm's wrist 1 (a {WRIST_1_RADIUS:g} m disc beside the hand) passes "
            f"{-wrist_gap[i]:.3f} m into the wall at t = {t_worst:.2f} s"
        )
    elif ok:
        detail += f"; wrist 1 keeps {wrist_gap[i]:.3f} m from the walls"
        if wrist_gap[i] < worst_gap:
            worst_gap, t_worst = float(wrist_gap[i]), float(t[sel[i]])
    check = Check("arm", bool(ok), worst_gap, -CLEARANCE_TOL, "m", _time(t_worst), detail)
    return check, metrics


def _contact_faces(scene: Scene, plan: Plan, t: Array) -> tuple[Array, Array, Array]:
    """At plan times ``t`` (S,) where the door moves: the sign of the contacted face's normal
    (-sin, cos) of the panel angle, the contact point's distance from the hinge along the panel
    [m], and its offset off the panel's mid-plane [m] (a grasp's grip point stands ``[door]
    handle_offset`` off, a push touches the face); the start-side handle where no contact of
    the schedule covers a time (check_contact reports those)."""
    side, door = _start_side(scene), scene.door
    face = np.full(t.shape, side)
    along = np.full(t.shape, door.handle_distance)
    offset = np.full(t.shape, door.handle_offset)
    taken = np.zeros(t.shape, dtype=bool)
    for c in plan.contacts:
        now = c.covers(t) & ~taken
        face[now] = side * c.face_sign
        along[now] = c.distance
        offset[now] = 0.5 * door.thickness if c.mode == "push" else door.handle_offset
        taken |= now
    return face, along, offset


def _wrist_1_gaps(scene: Scene, geo: dict[str, Any], mount: Array, grip: Array) -> Array:
    """Signed distance (S,) of the wrist-1 disc to the walls (slabs) [m]."""
    d = mount - grip
    u = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
    left = np.column_stack([-u[:, 1], u[:, 0]])
    c = grip + WRIST_1_CENTRE[0] * u + WRIST_1_CENTRE[1] * left
    half = 0.5 * scene.wall_thickness
    walls = np.minimum.reduce([_point_slab_signed(c, a, b, half) for a, b in geo["walls"]])
    return walls - WRIST_1_RADIUS


def _arm_wall_gap(m: Array, wrist: Array, a: Array, b: Array, half: float) -> Array:
    """Signed distance (S,) of the arm segments [m, wrist] (S, 2) to the wall [a, b]: to its
    slab (+- ``half`` across), or to its line when it has no thickness [m]."""
    if half <= 0.0:
        return np.minimum(_segment_distance(np.asarray(b), m, wrist),
                          _segment_distance(np.asarray(a), m, wrist))  # fmt: skip
    slab = np.broadcast_to(_slab(a, b, half), (len(m), 4, 2))
    return _polygon_segment_signed(slab, m, wrist)


def _start_side(scene: Scene) -> float:
    """+1 if the start lies on the wall normal's side, else -1 (from the raw door fields)."""
    geo = _door_geometry(scene)
    start = np.array([scene.start.x, scene.start.y])
    return 1.0 if float(np.dot(start - geo["hinge"], geo["n"])) > 0 else -1.0


def check_rate_limits(scene: Scene, plan: Plan) -> list[Result]:
    """Speed, turn rate and door rate within the robot's limits on every interval."""
    robot = scene.robot
    vf, vl = plan.body_velocity
    dt = np.diff(plan.t)
    dt = np.where(dt > 0.0, dt, np.nan)
    # the larger of what the controls say and what the knots imply (a chord is never longer
    # than the arc, so chord / dt <= speed for a consistent plan)
    # (less a drift of KNOT_DRIFT_TOL per interval that a converged solver may leave)
    chord = np.maximum(np.hypot(np.diff(plan.x), np.diff(plan.y)) - KNOT_DRIFT_TOL, 0.0) / dt
    turn = np.maximum(np.abs(np.diff(plan.theta_base)) - KNOT_DRIFT_TOL, 0.0) / dt
    swing = np.maximum(np.abs(np.diff(plan.theta_door)) - KNOT_DRIFT_TOL, 0.0) / dt
    specs = [
        (
            "speed",
            "speed",
            np.fmax(np.hypot(vf, vl), chord),
            robot.max_speed,
            "m/s",
            "max_speed",
            "max_speed_m_s",
        ),
        (
            "turn_rate",
            "|omega_base|",
            np.fmax(np.abs(plan.controls["omega_base"]), turn),
            robot.max_turn_rate,
            "rad/s",
            "max_turn_rate",
            "max_turn_rate_rad_s",
        ),
        (
            "door_rate",
            "|omega_door|",
            np.fmax(np.abs(plan.controls["omega_door"]), swing),
            robot.max_door_rate,
            "rad/s",
            "max_door_rate",
            "max_door_rate_rad_s",
        ),
    ]
    out = []
    for name, label, values, bound, unit, bound_name, key in specs:
        limit = bound * (1.0 + RATE_REL_TOL) + RATE_ABS_TOL
        k = _worst_index(values, largest=True)
        worst = float(values[k])
        ok = worst <= limit
        verb = "within" if ok else "exceeds"
        detail = (
            f"{label} {worst:.4g} {unit} over t = [{plan.t[k]:.2f}, {plan.t[k + 1]:.2f}] s "
            f"{verb} {bound_name} {bound:g} {unit}"
        )
        out.append(
            (Check(name, bool(ok), worst, limit, unit, _time(plan.t[k]), detail), {key: worst})
        )
    return out


def check_kinematics(scene: Scene, plan: Plan) -> Result:
    """Knot k+1 is where interval k's controls lead from knot k; worst = position defect [m]."""
    px, py, pth, pdoor = predicted_knots(plan)
    pos = np.hypot(px - plan.x[1:], py - plan.y[1:])
    head = np.abs(pth - plan.theta_base[1:])
    door = np.abs(pdoor - plan.theta_door[1:])
    k = _worst_index(pos, largest=True)
    kh = _worst_index(head, largest=True)
    kd = _worst_index(door, largest=True)
    worst, worst_h, worst_d = float(pos[k]), float(head[kh]), float(door[kd])
    problems = []
    if plan.drive != scene.robot.drive:
        problems.append(
            f"the plan is for drive {plan.drive!r} but the robot's drive is {scene.robot.drive!r}"
        )
    if not worst <= KINEMATIC_TOL:
        problems.append(
            f"knot {k + 1} is {worst:.4g} m from where the controls of interval {k} "
            f"(t = {plan.t[k]:.2f} s) lead (allowed {KINEMATIC_TOL:g} m)"
        )
    if not worst_h <= HEADING_DEFECT_TOL:
        problems.append(
            f"heading at knot {kh + 1} is {worst_h:.4g} rad off theta_base + "
            f"omega_base*dt (allowed {HEADING_DEFECT_TOL:g} rad)"
        )
    if not worst_d <= DOOR_DEFECT_TOL:
        problems.append(
            f"door angle at knot {kd + 1} is {worst_d:.4g} rad off theta_door + "
            f"omega_door*dt (allowed {DOOR_DEFECT_TOL:g} rad)"
        )
    if problems:
        detail = "; ".join(problems)
    else:
        detail = (
            f"knots follow the controls: defects at most {worst:.2g} m, "
            f"{worst_h:.2g} rad heading, {worst_d:.2g} rad door"
        )
    check = Check("kinematics", not problems, worst, KINEMATIC_TOL, "m", _time(plan.t[k]), detail)
    return check, {
        "max_kinematic_defect_m": worst,
        "max_heading_defect_rad": worst_h,
        "max_door_defect_rad": worst_d,
    }


def check_side_slip(scene: Scene, plan: Plan) -> Result:
    """Unicycle only: each knot chord runs along the interval's mean heading [m]."""
    if scene.robot.drive != "unicycle":
        check = Check(
            "side_slip",
            True,
            0.0,
            SIDE_SLIP_TOL,
            "m",
            None,
            f"not applicable to drive {scene.robot.drive!r}",
        )
        return check, {"max_side_slip_m": 0.0}
    dx, dy = np.diff(plan.x), np.diff(plan.y)
    mean = 0.5 * (plan.theta_base[:-1] + plan.theta_base[1:])
    slip = np.abs(-np.sin(mean) * dx + np.cos(mean) * dy)
    k = _worst_index(slip, largest=True)
    worst = float(slip[k])
    ok = worst <= SIDE_SLIP_TOL
    detail = (
        f"chord of interval {k} (t = [{plan.t[k]:.2f}, {plan.t[k + 1]:.2f}] s) runs "
        f"{worst:.4g} m sideways of its mean heading (allowed {SIDE_SLIP_TOL:g} m)"
    )
    check = Check("side_slip", bool(ok), worst, SIDE_SLIP_TOL, "m", _time(plan.t[k]), detail)
    return check, {"max_side_slip_m": worst}


def check_bounds(scene: Scene, plan: Plan, substeps: int = MIN_SUBSTEPS) -> Result:
    """The whole base (its polygon's corners, or its disc) stays inside scene.bounds on the fine
    grid (if bounds are set): the box's sides are walls to it [m]."""
    if scene.bounds is None:
        check = Check("bounds", True, 0.0, BOUNDS_TOL, "m", None, "the scene sets no bounds")
        return check, {"max_bounds_violation_m": 0.0}
    (x0, x1), (y0, y1) = scene.bounds
    t, x, y, heading, _ = _sample_points(plan, substeps)
    poly = _outline(scene, x, y, heading)
    if poly is None:  # a disc: its centre +- radius
        r = float(scene.robot.radius or 0.0)
        lo_x, hi_x, lo_y, hi_y = x - r, x + r, y - r, y + r
    else:
        lo_x, hi_x = poly[..., 0].min(axis=1), poly[..., 0].max(axis=1)
        lo_y, hi_y = poly[..., 1].min(axis=1), poly[..., 1].max(axis=1)
    excursion = np.maximum.reduce([x0 - lo_x, hi_x - x1, y0 - lo_y, hi_y - y1, np.zeros_like(x)])
    i = _worst_index(excursion, largest=True)
    worst = float(excursion[i])
    ok = worst <= BOUNDS_TOL
    box = f"x in [{x0:g}, {x1:g}], y in [{y0:g}, {y1:g}] m"
    if ok:
        detail = f"the base stays within the bounds {box}"
    else:
        detail = (
            f"the base (centre ({x[i]:.3f}, {y[i]:.3f}) m) leaves the bounds {box} by "
            f"{worst:.3f} m at t = {t[i]:.2f} s (allowed {BOUNDS_TOL:g} m)"
        )
    check = Check("bounds", bool(ok), worst, BOUNDS_TOL, "m", _time(t[i]), detail)
    return check, {"max_bounds_violation_m": worst}


# ---- helpers ---------------------------------------------------------------------------------


def check_doorway(scene: Scene, plan: Plan, substeps: int = MIN_SUBSTEPS) -> Result:
    """The base centre crosses the wall's line only through the doorway, between the jambs.

    worst = largest distance of a crossing point outside [hinge, far jamb] along the wall [m].
    """
    geo = _door_geometry(scene)
    t, x, y, _, _ = interpolate(plan, substeps)  # in time order
    rel = np.column_stack([x, y]) - geo["hinge"]
    side = rel @ geo["n"]
    along = rel @ geo["e"]
    width = scene.door.width
    positive = side > 0.0  # a sample exactly on the line counts as the negative side
    idx = np.flatnonzero(positive[:-1] != positive[1:])
    if idx.size == 0:  # (then the goal, on the other side, is not reached: see "goal")
        check = Check(
            "doorway", True, 0.0, CLEARANCE_TOL, "m", None, "the base never crosses the wall's line"
        )
        return check, {"doorway_crossings": 0}
    den = side[idx] - side[idx + 1]
    f = np.where(den != 0.0, side[idx] / np.where(den != 0.0, den, 1.0), 0.0)
    u = along[idx] + f * (along[idx + 1] - along[idx])
    outside = np.maximum(np.maximum(-u, u - width), 0.0)
    j = _worst_index(outside, largest=True)
    worst = float(outside[j])
    tc = float(t[idx[j]] + f[j] * (t[idx[j] + 1] - t[idx[j]]))
    ok = worst <= CLEARANCE_TOL
    detail = (
        f"the base crosses the wall line {idx.size} time(s), all through the doorway"
        if ok
        else f"the base crosses the wall line {worst:.3f} m outside the doorway at "
        f"t = {tc:.2f} s: it goes around the wall, not through the door"
    )
    check = Check("doorway", bool(ok), worst, CLEARANCE_TOL, "m", _time(tc), detail)
    return check, {"doorway_crossings": int(idx.size)}


def check_panel_sweep(scene: Scene, plan: Plan, substeps: int = MIN_SUBSTEPS) -> Result:
    """The moving door panel keeps clear of every disc obstacle on the fine grid [m]."""
    if not scene.obstacles:
        check = Check(
            "panel_sweep",
            True,
            math.inf,
            -CLEARANCE_TOL,
            "m",
            None,
            "no obstacles for the panel to hit",
        )
        return check, {"min_panel_obstacle_clearance_m": None}
    t, _, _, _, angle = _sample_points(plan, substeps)
    hinge = np.asarray(scene.door.hinge, dtype=float)
    edge = hinge + scene.door.width * np.column_stack([np.cos(angle), np.sin(angle)])
    table = np.vstack(
        [
            _segment_distance(np.asarray(o.center, dtype=float), hinge, edge) - o.radius
            for o in scene.obstacles
        ]
    )
    flat = _worst_index(table.ravel(), largest=False)
    i, k = divmod(flat, table.shape[1])
    worst = float(table[i, k])
    ok = worst >= -CLEARANCE_TOL
    detail = (
        f"the panel passes obstacles[{i}] {worst:.3f} m away at t = {t[k]:.2f} s"
        if ok
        else f"the door panel hits obstacles[{i}] ({-worst:.3f} m deep) at t = {t[k]:.2f} s"
    )
    check = Check("panel_sweep", bool(ok), worst, -CLEARANCE_TOL, "m", _time(t[k]), detail)
    return check, {"min_panel_obstacle_clearance_m": worst}


CLOSER_STEP = 0.01  # [m] the free edge moves at most this far between two sampled panel angles


def check_closer(scene: Scene, plan: Plan, substeps: int = MIN_SUBSTEPS) -> Result:
    """A door with a closer (``[door] closer_stiffness`` > 0) swings shut once it is let go:
    after the schedule's last contact ends, the base keeps clear of the panel at every angle
    between the angle it was let go at and closed, on the fine grid [m] (the door is never left
    free while it would close on the robot's path); nor is it let go between two contacts (it
    would swing meanwhile).

    worst = smallest clearance of the base to that swept panel after the release [m]."""
    door = scene.door
    if door.closer_stiffness <= 0.0:
        check = Check("closer", True, math.inf, -CLEARANCE_TOL, "m", None, "no door closer")
        return check, {"min_closer_clearance_m": None}
    gaps = [
        (a.t_end, b.t_start)
        for a, b in itertools.pairwise(plan.contacts)
        if b.t_start > a.t_end + 1e-9
    ]
    if gaps:  # the door is free between two contacts, and its closer swings it meanwhile
        t_free, t_next = gaps[0]
        detail = (
            f"the door is let go at t = {t_free:.2f} s and taken again at {t_next:.2f} s: its "
            "closer swings it shut in between; hold a door with a closer from its first motion "
            "until the base has cleared the panel's sweep"
        )
        return Check("closer", False, -math.inf, -CLEARANCE_TOL, "m", t_free, detail), {
            "min_closer_clearance_m": None
        }
    if plan.contacts:
        released = max(c.t_end for c in plan.contacts)
    else:  # a plan without a schedule: the door's last motion ends its contact
        moving = _door_moving(plan)
        if not np.any(moving):  # never opened: nothing to close
            check = Check(
                "closer", True, math.inf, -CLEARANCE_TOL, "m", None, "the door never moves"
            )
            return check, {"min_closer_clearance_m": None}
        released = float(plan.t[np.flatnonzero(moving)[-1] + 1])
    t, x, y, heading, angle = _sample_points(plan, substeps)
    after = t >= released - 1e-9
    order = np.argsort(t)
    at_release = float(np.interp(released, t[order], angle[order]))
    count = max(2, math.ceil(door.width * abs(at_release - door.closed_angle) / CLOSER_STEP) + 1)
    angles = np.linspace(door.closed_angle, at_release, count)
    hinge = np.asarray(door.hinge, dtype=float)
    pose = (x[after], y[after], heading[after])
    table = np.vstack(
        [
            _base_clearance(
                scene, pose, hinge, hinge + door.width * np.array([math.cos(a), math.sin(a)]),
                0.5 * door.thickness,
            )
            for a in angles
        ]
    )  # fmt: skip
    flat = _worst_index(table.ravel(), largest=False)
    i, k = divmod(flat, table.shape[1])
    worst, tk = float(table[i, k]), float(t[after][k])
    ok = worst >= -CLEARANCE_TOL
    opened = math.degrees(abs(angles[i] - door.closed_angle))
    detail = (
        f"let go at t = {released:.2f} s, the closing panel keeps {worst:.3f} m from the base"
        if ok
        else f"the door is let go at t = {released:.2f} s and its closer swings it onto the base "
        f"(at {opened:.0f} deg open, {-worst:.3f} m deep, base at t = {tk:.2f} s): keep a "
        "contact until the base has cleared the panel's sweep"
    )
    check = Check("closer", bool(ok), worst, -CLEARANCE_TOL, "m", _time(tk), detail)
    return check, {"min_closer_clearance_m": worst}


def _sample_points(plan: Plan, substeps: int) -> tuple[Array, Array, Array, Array, Array]:
    """(t, x, y, theta_base, theta_door) of the fine grid plus every interval's integrated end
    point."""
    t, x, y, heading, door = interpolate(plan, substeps)
    ex, ey, eh, _ = predicted_knots(plan)
    return (
        np.concatenate([t, plan.t[1:]]),
        np.concatenate([x, ex]),
        np.concatenate([y, ey]),
        np.concatenate([heading, eh]),
        np.concatenate([door, plan.theta_door[1:]]),
    )


def _require_consistent(plan: Plan) -> None:
    """Refuse a plan whose arrays cannot be lined up (a programming error, not a bad plan)."""
    n1 = len(plan.t)
    if plan.t.ndim != 1 or n1 < 2:
        raise ValueError(f"plan.t must be 1-D with at least 2 knots, got shape {plan.t.shape}")
    for name in STATE_NAMES:
        if getattr(plan, name).shape != (n1,):
            raise ValueError(
                f"plan.{name} has shape {getattr(plan, name).shape}, expected ({n1},) like plan.t"
            )
    if plan.drive not in CONTROL_NAMES:
        raise ValueError(f"plan.drive = {plan.drive!r} must be one of {', '.join(CONTROL_NAMES)}")
    for name in CONTROL_NAMES[plan.drive]:
        if name not in plan.controls:
            raise ValueError(f"plan.controls lacks {name!r} for drive {plan.drive!r}")
        if plan.controls[name].shape != (n1 - 1,):
            raise ValueError(
                f"plan.controls[{name!r}] has shape {plan.controls[name].shape}, "
                f"expected ({n1 - 1},): one value per interval"
            )


def _worst_index(values: Array, *, largest: bool) -> int:
    """Index of the worst entry; any non-finite entry counts as worst of all."""
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        return int(bad[0])
    return int(np.argmax(values)) if largest else int(np.argmin(values))


def _time(t: float) -> float | None:
    return float(t) if math.isfinite(t) else None


def _json_float(v: Metric) -> Metric:
    """JSON-safe number: ints kept, non-finite floats -> None."""
    if v is None or isinstance(v, int):
        return v
    return float(v) if math.isfinite(v) else None
