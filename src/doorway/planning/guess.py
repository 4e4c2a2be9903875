"""Initial guesses: the paper's straight line, and a collision-free three-phase guess.

The three-phase guess (approach, manipulate, exit) is what makes pull doors solvable:

1. *approach*: a collision-free polyline (visibility graph around the inflated walls, the closed
   panel and the discs) from the start to a grasp pose beside the handle;
2. *manipulate*: while the door swings from closed to open, the base keeps a slowly varying polar
   position ``hinge + rho [cos, sin](theta_door + side * beta)`` relative to the panel. ``side`` is
   the start's side of the wall, so on a push door the base follows behind the panel and on a pull
   door it backs away around the hinge, ahead of the panel. ``rho`` and ``beta`` (start and end
   values) are picked by a vectorised search for the largest clearance/reach margin;
3. *exit*: a collision-free polyline around the open panel to the goal.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace

import numpy as np
import numpy.random  # imported here, not lazily inside the first plan

from ..exceptions import PlanningError
from ..geometry import (
    points_segments_distance,
    rotate,
    segment_distance_sq_xy,
    segment_distance_xy,
    segments_distance,
)
from ..kinematics import unwrap_near
from ..scene import Scene
from .formulation import REACH_TIME, RELEASE_TIME

GUESS_BUFFER = 0.04  # [m] extra clearance the guess keeps beyond R_base + d_s (at most)
InBounds = Callable[[np.ndarray, float], np.ndarray]  # (points (..., 2), inset [m]) -> mask
BOUNDS_INSET = 0.02  # [m] the arc search keeps the base's centre this far inside [bounds] too
STRAIGHT_PUSH_STEP = 0.15  # [m] farthest the straight push's base moves per door-angle sample
NOMINAL_SPEED_FRACTION = 0.6  # [-] fraction of the speed limits used to allocate time to phases
DOOR_PHASE_SLACK = 1.15  # [-] the manipulation phase gets at least this times the time the door
# needs at its rate limit


@dataclass(frozen=True)
class GuessContact:
    """One contact of a guess's schedule: held from knot ``first`` to knot ``last`` (the door
    moves on the steps between), then the base stands still ``release`` steps (the gripper
    lets go and backs off)."""

    first: int
    last: int
    mode: str = "grasp"  # "grasp" or "push" (doorway.contacts.MODES)
    face: str = "start_side"  # "start_side" or "goal_side"
    release: int = 0
    moving: tuple[int, int] | None = None  # (first, last) knot of the steps the door may move
    # on, inside the contact (a replan's: inside the executor's contact); None: the contact's


@dataclass(frozen=True)
class Guess:
    states: np.ndarray  # (N+1, 4)
    controls: np.ndarray  # (N, nu)
    t: np.ndarray  # (N+1,) [s]
    phases: tuple[int, int, int]  # intervals in approach, manipulate, exit (sum N)
    release: int = 0  # the first this many steps of the exit phase hold the base still
    contacts: tuple[GuessContact, ...] = ()  # the schedule; () is one start-side grasp over the
    # manipulation phase, released for ``release`` steps

    @property
    def schedule(self) -> tuple[GuessContact, ...]:
        """The contacts, in order (one start-side grasp when none are given)."""
        if self.contacts:
            return self.contacts
        n_app, n_man, _ = self.phases
        return (GuessContact(n_app, n_app + n_man, release=self.release),)

    @property
    def piece_kinds(self) -> tuple[str, ...]:
        """What each piece between the schedule's events is (see :attr:`pieces`)."""
        kinds = ["approach"]
        for j, c in enumerate(self.schedule):
            kinds += ["contact", *(["release"] if c.release else [])]
            kinds.append("transit" if j + 1 < len(self.schedule) else "exit")
        return tuple(kinds)

    @property
    def pieces(self) -> tuple[int, ...]:
        """Steps of each piece between the schedule's events: the approach, then per contact
        the contact, its release (when it has one) and the way on (to the next contact, or the
        exit)."""
        events = [0]
        for c in self.schedule:
            events += [c.first, c.last, *([c.last + c.release] if c.release else [])]
        events.append(len(self.controls))
        return tuple(int(b - a) for a, b in itertools.pairwise(events))


def straight_line_guess(scene: Scene, goal_heading: float) -> Guess:
    """The paper-style guess: every state interpolated linearly from start to goal."""
    n, T = scene.planner.steps, scene.planner.duration
    s = np.linspace(0.0, 1.0, n + 1)
    st, g, door = scene.start, scene.goal, scene.door
    states = np.column_stack(
        [
            st.x + s * (g.x - st.x),
            st.y + s * (g.y - st.y),
            st.heading + s * (goal_heading - st.heading),
            door.closed_angle + s * door.swing,
        ]
    )
    t = s * T
    return Guess(states, _controls_from_states(scene, states, t), t, (0, n, 0))


def three_phase_guess(
    scene: Scene, effort: float = 1.0, seed: int = 0, straight_push: bool = True
) -> Guess:
    """Collision-free approach / manipulate / exit guess (see module docstring).

    The geometry is worked out in the door's own frame (hinge at the origin, closed panel along
    +x) and mapped back, so a rotated and translated scene gets exactly the moved guess.
    ``effort`` scales the size of the random arc search (1 is thorough, ~0.15 s; the planner's
    first attempt uses 1/16) and ``seed`` seeds it (the planner's fallbacks use others).
    ``straight_push`` False leaves out the straight push of a long footprint (it does not depend
    on the seed, so a fallback that wants another start must leave it out).
    """
    world = scene
    hinge, phi = np.array(world.door.hinge), world.door.closed_angle
    canon = world.transformed(-phi, tuple(-rotate(hinge, -phi)))  # canonical; bounds dropped
    try:
        route = _route(world, canon, effort, seed, straight_push)
    except PlanningError as first:
        if world.robot.drive != "omni" or math.hypot(*world.robot.arm_mount) < 1e-9:
            raise
        # an omni base with its arm off the centre: its guess turns the base evenly from the
        # start's heading to the goal's whatever the path, so the arc search keeps the mount's
        # offset inside the reach annulus both ways round; where that leaves no arc, the guess
        # is a unicycle's (the base along its path, the mount placed with that heading), which
        # an omni base can drive as well
        world, canon = _as_unicycle(world), _as_unicycle(canon)
        try:
            route = _route(world, canon, effort, seed, straight_push)
        except PlanningError:
            raise first from None
    heads = _route_headings(world, canon, route)
    counts = _knot_counts(world, canon, route, heads)
    xy, heading, door_man = _knots(canon, route, heads, counts)
    n_app, n_man, n_exit, n_hold = counts
    xy = rotate(xy, phi) + hinge
    xy[0] = (world.start.x, world.start.y)
    heading = heading + phi
    heading[0] = world.start.heading
    door = world.door
    theta_door = np.concatenate(
        [
            np.full(n_app + 1, door.closed_angle),
            door_man[1:] + phi,
            np.full(n_exit, door.open_angle),
        ]
    )
    states = np.column_stack([xy, heading, theta_door])
    n, T = world.planner.steps, world.planner.duration
    t = np.linspace(0.0, T, n + 1)
    controls = _controls_from_states(scene, states, t)  # the scene's own drive
    contacts: tuple[GuessContact, ...] = ()
    if door.closer_stiffness > 0.0:  # held until the base has left the closing panel's way
        last = closer_release(world, states, n_app + n_man)
        contacts = (GuessContact(n_app, last, release=n_hold),)
    return Guess(states, controls, t, (n_app, n_man, n_exit), n_hold, contacts)


def closer_release(scene: Scene, states: np.ndarray, opened: int) -> int:
    """The first knot from ``opened`` (the door open) after which the base's covering discs keep
    ``R + d_s`` off the panel at every angle between closed and its own (a door closer swings
    it shut when it is let go; the grasp is held until then). Raises PlanningError when the
    base never leaves that sweep (the goal is in it)."""
    robot, door = scene.robot, scene.door
    hinge = np.asarray(door.hinge, dtype=float)
    need = robot.clearance_radius + 0.5 * door.thickness + GUESS_BUFFER
    centers = np.asarray(robot.cover.centers, dtype=float)  # (c, 2) base frame
    angle = states[:, 3]
    q = states[:, None, :2] + rotate(centers[None], states[:, 2:3])  # (N+1, c, 2) world
    count = max(2, math.ceil(door.width * abs(door.swing) / 0.02) + 1)
    fractions = np.linspace(0.0, 1.0, count)
    clear = np.ones(len(states), dtype=bool)
    for k in range(opened, len(states)):
        a = door.closed_angle + fractions * (angle[k] - door.closed_angle)
        edge = hinge + door.width * np.column_stack([np.cos(a), np.sin(a)])
        gap = points_segments_distance(q[k][:, None, :], hinge, edge[None, :, :])
        clear[k] = bool(np.all(gap >= need))
    blocked = np.flatnonzero(~clear[opened:])
    if blocked.size and blocked[-1] + opened == len(states) - 1:
        raise PlanningError(
            "the goal is in the way of the door's closer ([door] closer_stiffness > 0): the "
            "panel would swing shut onto the base when it is let go; put the goal more than "
            f"about {door.width + robot.cover.radius:.2f} m from the hinge, past the panel's sweep"
        )
    return opened + (int(blocked[-1]) + 1 if blocked.size else 0)


def _as_unicycle(scene: Scene) -> Scene:
    """``scene`` with its robot's drive a unicycle's (for an omni base's fallback guess)."""
    return replace(scene, robot=replace(scene.robot, drive="unicycle"))


@dataclass(frozen=True)
class _Route:
    """The guess's way in the door's frame: start -> grasp pose, the manipulation arc, and the
    open door -> goal."""

    approach: np.ndarray  # (k, 2) polyline [m]
    arc: np.ndarray  # (m, 2) base positions while the door swings [m]
    exit: np.ndarray  # (j, 2) polyline [m]
    reverse: bool | None  # the base backs along the arc (None: either way round)


def route_margins(world: Scene, scene: Scene) -> tuple[InBounds | None, float, float]:
    """(the [bounds] test in the door's frame or None, the guess's inflation [m], its reach
    pad [m]) of ``world`` (``scene`` is it in the door's frame): the margins a guess's route
    keeps beyond the planner's."""
    robot, door = world.robot, scene.door
    hinge, phi = np.array(world.door.hinge), world.door.closed_angle
    body = robot.cover.radius  # [m] the footprint's half-width, about: the planner keeps the
    # footprint's corners inside the box; the guess keeps the centre this much more inside it

    def in_world_bounds(p: np.ndarray, inset: float) -> np.ndarray:
        return _in_bounds(world, rotate(p, phi) + hinge, inset + body)

    inside = None if world.bounds is None else in_world_bounds  # None: no box to test
    # the guess keeps a buffer beyond R_base + d_s, smaller on doors with little slack (the
    # narrower of the doorway and the gap the open panel leaves to the far jamb)
    gap = door.width * min(1.0, math.sin(min(abs(door.swing), 0.5 * math.pi)))
    slack = 0.5 * gap - (robot.clearance_radius)
    infl = robot.clearance_radius + min(GUESS_BUFFER, 0.3 * slack)
    reach_pad = min(0.03, 0.25 * (robot.r_max - robot.r_min))
    return inside, infl, reach_pad


def _route(
    world: Scene, scene: Scene, effort: float, seed: int, straight_push: bool = True
) -> _Route:
    """The first manipulation arc (lazily searched, best first) that the approach and the exit
    reach without collision, in ``scene`` (``world`` in the door's frame); with the guess's
    buffer first and, on a tight door, again with the bare planner margins."""
    robot, door = world.robot, scene.door
    inside, infl, reach_pad = route_margins(world, scene)
    start = np.array([scene.start.x, scene.start.y])
    goal = np.array([scene.goal.x, scene.goal.y])
    error: PlanningError | None = None
    for margins in ((infl, reach_pad), (robot.clearance_radius, 0.0)):
        try:
            # the arcs are searched lazily: the alternatives only when the first is blocked
            for arc, reverse in _manipulation_arcs(
                scene, *margins, inside, effort=effort, seed=seed, straight_push=straight_push
            ):
                try:
                    approach = _free_path(
                        scene, start, arc[0], door.closed_angle, margins[0], inside,
                        "from the start to the handle of the closed door",
                    )  # fmt: skip
                    exit_path = _free_path(
                        scene, arc[-1], goal, door.open_angle, margins[0], inside,
                        "from the open door to the goal",
                    )  # fmt: skip
                except PlanningError as exc:
                    error = exc
                    continue
                return _Route(approach, arc, exit_path, reverse)
        except PlanningError as exc:  # no arc at all with these margins
            error = exc
    assert error is not None
    raise error


@dataclass(frozen=True)
class _Headings:
    """Headings along the route (door frame) and the time each phase needs at nominal speed."""

    start: float  # [rad]
    goal: float  # [rad]
    approach: np.ndarray  # per approach segment [rad]
    arc: np.ndarray  # per arc point [rad]
    exit: np.ndarray  # per exit segment [rad]
    times: np.ndarray  # (3,) approach, manipulation, exit [s]


def _route_headings(world: Scene, scene: Scene, route: _Route) -> _Headings:
    """Headings in the door's frame (world heading - phi, so the guess moves with the scene)
    and the phase times at NOMINAL_SPEED_FRACTION of the limits."""
    robot, door, phi = world.robot, scene.door, world.door.closed_angle
    frac = NOMINAL_SPEED_FRACTION
    v_nom, w_nom = frac * robot.max_speed, frac * robot.max_turn_rate
    unicycle = robot.drive == "unicycle"
    approach, arc, exit_path = route.approach, route.arc, route.exit
    h_start = world.start.heading - phi
    h_goal = unwrap_near(world.goal.heading - phi, h_start)
    s_man = np.linspace(0.0, 1.0, 2 * len(arc))
    arc_s = np.linspace(0.0, 1.0, len(arc))
    arc_fine = np.column_stack(
        [np.interp(s_man, arc_s, arc[:, 0]), np.interp(s_man, arc_s, arc[:, 1])]
    )
    app_heads = _segment_headings(approach, h_start)
    h_app = app_heads[-1] if app_heads.size else h_start
    h_arc = _tangent(arc_fine)  # None: the base stands while the door swings
    if h_arc is None or route.reverse is None:  # either way round: the one nearer the approach
        h_arc = h_app
    else:
        h_arc = unwrap_near(h_arc + math.pi * route.reverse, h_app)
    man_heads = _path_headings(arc_fine, h_arc)
    exit_heads = _segment_headings(exit_path, man_heads[-1])
    t_app = _drive_time(approach, h_start, app_heads, man_heads[0], v_nom, w_nom, unicycle)
    t_man = max(abs(door.swing) / (frac * robot.max_door_rate), _length(arc[:, :2]) / v_nom)
    t_exit = _drive_time(exit_path, man_heads[-1], exit_heads, h_goal, v_nom, w_nom, unicycle)
    times = np.array([t_app, t_man, t_exit])
    return _Headings(h_start, h_goal, app_heads, man_heads, exit_heads, times)


def _knot_counts(
    world: Scene, scene: Scene, route: _Route, heads: _Headings
) -> tuple[int, int, int, int]:
    """(approach, manipulation, exit, release) steps of the horizon. The release's steps come
    first (after a pull the base stands still that long), then the rest of the horizon in
    proportion to the time each phase needs. A push releases while the base drives on through
    the doorway: standing there while the arm stowed, then turning, swept the upper arm into
    the jamb (4 of 46 pushes of bench --simulate). Raises PlanningError when the horizon is
    too short at full speed (without the guess's turns in place: the optimiser turns while
    driving)."""
    robot, door = world.robot, scene.door
    n, T = scene.planner.steps, scene.planner.duration
    frac = NOMINAL_SPEED_FRACTION
    v_nom = frac * robot.max_speed
    release = RELEASE_TIME if world.door_type == "pull" else 0.0
    t_reach = max(_length(route.approach) / v_nom * frac, REACH_TIME)  # the arm reaches meanwhile
    need = t_reach + (heads.times[1] + _length(route.exit) / v_nom) * frac + release
    if need > T:
        raise PlanningError(
            f"the door needs at least about {need:.1f} s at full speed but [planner] duration = "
            f"{T:g} s; raise [planner] duration (and steps)"
        )
    n_hold = min(math.ceil(release / (T / n) - 1e-9), n // 4)
    counts = _phase_counts(heads.times, n, T / n, n_hold, abs(door.swing) / robot.max_door_rate)
    n_app, n_man, n_drive = (int(c) for c in counts)
    return n_app, n_man, n_drive + n_hold, n_hold


def _knots(
    scene: Scene, route: _Route, heads: _Headings, counts: tuple[int, int, int, int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Base positions (N+1, 2) and headings (N+1,) of every knot in the door's frame, and the
    door angles of the manipulation's knots (n_man + 1,)."""
    robot, door = scene.robot, scene.door
    n_app, n_man, n_exit, n_hold = counts
    n_drive = n_exit - n_hold
    pts_man = arc_points(route.arc, n_man)
    door_man = door.closed_angle + np.linspace(0.0, 1.0, n_man + 1) * door.swing
    if robot.drive == "unicycle":
        # drive straight and turn in place: knots that a unicycle can actually connect
        frac = NOMINAL_SPEED_FRACTION
        head_man = _path_headings(pts_man, heads.arc[0])
        rates = (frac * robot.max_speed, frac * robot.max_turn_rate)
        pts_app, head_app = _drive_and_turn(
            route.approach, heads.start, heads.approach, head_man[0], n_app, rates
        )
        pts_exit, head_exit = _drive_and_turn(
            route.exit, head_man[-1], heads.exit, heads.goal, n_drive, rates
        )
    else:
        pts_app, pts_exit = _resample(route.approach, n_app + 1), _resample(route.exit, n_drive + 1)
        n = n_app + n_man + n_exit
        hs = heads.start + np.linspace(0.0, 1.0, n - n_hold + 1) * (heads.goal - heads.start)
        head_app, head_man, head_exit = np.split(hs, [n_app + 1, n_app + n_man + 1])
        head_man = np.concatenate([[head_app[-1]], head_man])
        head_exit = np.concatenate([[head_man[-1]], head_exit])
    # the release: the exit starts with n_hold steps in place
    pts_exit = np.vstack([np.repeat(pts_exit[:1], n_hold, axis=0), pts_exit])
    head_exit = np.concatenate([np.repeat(head_exit[:1], n_hold), head_exit])
    xy = np.vstack([pts_app, pts_man[1:], pts_exit[1:]])
    heading = np.concatenate([head_app, head_man[1:], head_exit[1:]])
    return xy, heading, door_man


def arc_points(arc: np.ndarray, count: int) -> np.ndarray:
    """``count + 1`` knots along an arc sampled at evenly spaced door angles."""
    s, arc_s = np.linspace(0.0, 1.0, count + 1), np.linspace(0.0, 1.0, len(arc))
    return np.column_stack([np.interp(s, arc_s, arc[:, 0]), np.interp(s, arc_s, arc[:, 1])])


def _phase_counts(
    times: np.ndarray, n: int, step: float, n_hold: int, door_time: float
) -> np.ndarray:
    """Knots of the approach, the opening and the exit (3,), sharing the ``n`` steps of
    ``step`` [s] less the release's ``n_hold``: in proportion to each phase's ``times`` [s] and
    at least 4 each; the opening at least DOOR_PHASE_SLACK times ``door_time`` [s] (the door at
    its rate limit: the base can turn while it drives, so approach and exit may take less than
    the guess's time, and a squeezed horizon takes from them); the approach at least
    REACH_TIME (the door does not move before the arm has reached the handle from stowed).
    Raises PlanningError when the approach cannot get it."""
    times = np.asarray(times, dtype=float) + 1e-3
    counts = np.maximum(4, np.round((n - n_hold) * times / times.sum())).astype(int)
    counts[int(np.argmax(counts))] += n - n_hold - counts.sum()
    least = math.ceil(DOOR_PHASE_SLACK * door_time / step)
    for _ in range(max(0, least - int(counts[1]))):
        i = 0 if counts[0] > counts[2] else 2
        if counts[i] <= 4:
            break
        counts[i] -= 1
        counts[1] += 1
    reach = math.ceil(REACH_TIME / step - 1e-9)
    for _ in range(max(0, reach - int(counts[0]))):
        i = 2 if counts[2] > 4 else 1
        if i == 1 and counts[1] <= least:
            break
        counts[i] -= 1
        counts[0] += 1
    if counts[0] < reach:
        raise PlanningError(
            f"the arm needs {REACH_TIME:g} s to reach the handle before the door moves, but the "
            f"other phases leave the approach {counts[0] * step:.1f} s of [planner] duration = "
            f"{n * step:g} s; raise [planner] duration (and steps)"
        )
    return counts


def _segment_headings(poly: np.ndarray, h0: float) -> np.ndarray:
    """Heading of each non-empty segment, driving forward or in reverse, whichever turns less."""
    out = []
    prev = h0
    for d in np.diff(poly, axis=0):
        if np.hypot(d[0], d[1]) < 1e-9:
            continue
        fwd = math.atan2(d[1], d[0])
        cands = (unwrap_near(fwd, prev), unwrap_near(fwd + math.pi, prev))
        prev = min(cands, key=lambda h: abs(h - prev))
        out.append(prev)
    return np.array(out)


def _tangent(pts: np.ndarray) -> float | None:
    """Heading of the first step of ``pts`` that moves [rad] (None if none does)."""
    for d in np.diff(pts, axis=0):
        if np.hypot(d[0], d[1]) > 1e-9:
            return math.atan2(d[1], d[0])
    return None


def _path_headings(pts: np.ndarray, h0: float) -> np.ndarray:
    """A heading per point of a finely sampled path (forward or reverse, whichever turns less)."""
    heads = np.empty(len(pts))
    prev = h0
    for k in range(len(pts)):
        d = pts[k + 1] - pts[k] if k + 1 < len(pts) else pts[k] - pts[k - 1]
        if np.hypot(d[0], d[1]) > 1e-9:
            fwd = math.atan2(d[1], d[0])
            cands = (unwrap_near(fwd, prev), unwrap_near(fwd + math.pi, prev))
            prev = min(cands, key=lambda h: abs(h - prev))
        heads[k] = prev
    return heads


def _drive_pieces(poly, h0, heads, h1) -> list[tuple[str, np.ndarray, np.ndarray, float, float]]:
    """(kind, p_from, p_to, h_from, h_to) pieces: turn to each segment's heading, then drive."""
    segs = [(a, b) for a, b in itertools.pairwise(poly) if np.hypot(*(b - a)) >= 1e-9]
    pieces = []
    h = h0
    for (a, b), hs in zip(segs, heads, strict=True):
        pieces.append(("turn", a, a, h, hs))
        pieces.append(("drive", a, b, hs, hs))
        h = hs
    end = poly[-1]
    pieces.append(("turn", end, end, h, unwrap_near(h1, h)))
    return pieces


def _drive_time(poly, h0, heads, h1, v: float, w: float, unicycle: bool) -> float:
    """Time to follow ``poly`` [s], turning in place at its corners when ``unicycle``."""
    if not unicycle:
        return _length(poly) / v
    total = 0.0
    for kind, a, b, ha, hb in _drive_pieces(poly, h0, heads, h1):
        total += np.hypot(*(b - a)) / v if kind == "drive" else abs(hb - ha) / w
    return total


def _drive_and_turn(
    poly, h0, heads, h1, n: int, rates: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """``n + 1`` knots (positions, headings) that turn in place and drive straight along ``poly``.

    Knot j sits at the fraction j/n of the pieces' total nominal time (``rates`` = nominal
    speed [m/s] and turn rate [rad/s]), so a unicycle with constant input per step connects them.
    """
    v, w = rates
    pieces = _drive_pieces(poly, h0, heads, h1)
    cost = np.array(
        [np.hypot(*(b - a)) / v if k == "drive" else abs(hb - ha) / w for k, a, b, ha, hb in pieces]
    )
    total = float(cost.sum())
    xy = np.empty((n + 1, 2))
    th = np.empty(n + 1)
    if total <= 1e-12:
        xy[:] = poly[-1]
        th[:] = h0
        return xy, th
    edges = np.concatenate([[0.0], np.cumsum(cost)])
    tau = np.linspace(0.0, total, n + 1)
    i = np.clip(np.searchsorted(edges, tau, side="right") - 1, 0, len(pieces) - 1)
    a = np.array([pc[1] for pc in pieces])[i]
    b = np.array([pc[2] for pc in pieces])[i]
    ha = np.array([pc[3] for pc in pieces])[i]
    hb = np.array([pc[4] for pc in pieces])[i]
    span = cost[i]
    f = np.where(span > 0.0, np.minimum(1.0, (tau - edges[i]) / np.where(span > 0, span, 1)), 0.0)
    xy[:] = a + f[:, None] * (b - a)
    th[:] = ha + f * (hb - ha)
    return xy, th


# ---- pieces --------------------------------------------------------------------------------


def _obstacle_segments(scene: Scene, door_angle: float) -> np.ndarray:
    segs = [*scene.wall_segments, (scene.door.hinge, scene.door.free_edge(door_angle))]
    return np.array(segs, dtype=float)  # (S, 2, 2)


def _discs(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    if not scene.obstacles:
        return np.zeros((0, 2)), np.zeros(0)
    return (
        np.array([o.center for o in scene.obstacles], dtype=float),
        np.array([o.radius for o in scene.obstacles], dtype=float),
    )


def _in_bounds(scene: Scene, p: np.ndarray, inset: float) -> np.ndarray:
    if scene.bounds is None:
        return np.ones(p.shape[:-1], dtype=bool)
    (x0, x1), (y0, y1) = scene.bounds
    return (
        (p[..., 0] >= x0 + inset)
        & (p[..., 0] <= x1 - inset)
        & (p[..., 1] >= y0 + inset)
        & (p[..., 1] <= y1 - inset)
    )


class _ArcScorer:
    """Base paths of arc candidates and their worst margins, for one scene (constants kept).

    A candidate ``params`` (C, 6) = (rho0, rhom, rho1, beta0, betam, beta1) is the base at
    distance rho from the hinge and angle beta off the panel, both piecewise linear in the swing
    fraction through start, middle and end values; it is sampled at the door angles ``theta``.
    """

    def __init__(
        self,
        scene: Scene,
        theta: np.ndarray,
        infl: float,
        reach_pad: float,
        inside: InBounds | None,
        face: int | None = None,
    ) -> None:
        door, robot = scene.door, scene.robot
        side = scene.start_side if face is None else face  # the held face's normal's sign
        self.theta, self.side, self.inside = theta, side, inside
        self.hx, self.hy = door.hinge
        s = np.linspace(0.0, 1.0, len(theta))
        self.w1 = np.clip(1.0 - 2.0 * s, 0.0, None)  # weight of the start value
        self.w3 = np.clip(2.0 * s - 1.0, 0.0, None)  # weight of the end value
        self.w2 = 1.0 - self.w1 - self.w3
        c, sn = np.cos(theta), np.sin(theta)
        self.handle = (self.hx + door.handle_distance * c, self.hy + door.handle_distance * sn)
        # the reach is the arm mount's. A unicycle's guess drives along the path's tangent (or
        # backs along it: a mount off the centre reaches differently either way), so the mount
        # is placed with that heading; an omni base's guess turns evenly from the start's
        # heading to the goal's whatever the path, so the reach is measured from the centre,
        # the mount's offset kept inside the annulus on both sides (if that leaves one)
        off = math.hypot(*robot.arm_mount)
        self.mount = robot.arm_mount if off > 1e-9 and robot.drive == "unicycle" else None
        if self.mount is not None or robot.r_max - robot.r_min - 2.0 * (reach_pad + off) < 0.05:
            off = 0.0
        self.reach = (robot.r_min + reach_pad + off, robot.r_max - reach_pad - off)
        # segments the base keeps infl from: the panel (moving with theta), then the walls
        self.segments = [(self.hx, self.hy, door.width * c, door.width * sn)]
        for a, b in scene.wall_segments:
            self.segments.append((a[0], a[1], b[0] - a[0], b[1] - a[1]))
        self.discs = [(o.center[0], o.center[1], o.radius + infl) for o in scene.obstacles]
        self.infl = infl
        self.normal = (-math.sin(theta[0]), math.cos(theta[0]))  # the panel where it is taken
        # a footprint's covering discs (off-centre ones only: the centre is scored as a point),
        # placed along the path's tangent, the heading the guess then drives with
        cover = robot.cover
        self.offsets = [c for c in cover.centers if math.hypot(*c) > 1e-9]
        self.centred = len(self.offsets) < len(cover.centers)

    def points(self, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Base positions (x, y), each (C, S), of the candidates."""
        rho = params[:, 0:1] * self.w1 + params[:, 1:2] * self.w2 + params[:, 2:3] * self.w3
        beta = params[:, 3:4] * self.w1 + params[:, 4:5] * self.w2 + params[:, 5:6] * self.w3
        ang = self.theta + self.side * beta
        return self.hx + rho * np.cos(ang), self.hy + rho * np.sin(ang)

    def path(self, params: np.ndarray) -> np.ndarray:
        """The base path (S, 2) of one candidate (6,)."""
        x, y = self.points(params[None])
        return np.column_stack([x[0], y[0]])

    @property
    def orientations(self) -> tuple[bool, ...]:
        """The base's ways along a path that score differently: forward, and backing too when
        the footprint or the mount is not symmetric about the base's centre."""
        return (False, True) if self.mount is not None or self.offsets else (False,)

    def margins(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Worst margin (C,) of each candidate to reach, panel, walls, discs and bounds [m],
        driving it forward or backing, whichever is better."""
        psi, inside = self._heading(x, y, None), self._inside(x, y)
        return np.max(
            [self._pointwise(x, y, psi, r, inside).min(axis=1) for r in self.orientations], 0
        )

    def reverse(self, path: np.ndarray, heading: float | None = None) -> bool | None:
        """Whether the base does better backing along ``path`` (S, 2) than driving forward
        (None: as well either way, as a symmetric base with its mount at the centre does)."""
        if len(self.orientations) == 1:
            return None
        x, y = path[None, :, 0], path[None, :, 1]
        fwd, back = (float(self.pointwise(x, y, heading, r).min()) for r in self.orientations)
        return None if abs(fwd - back) < 1e-9 else back > fwd

    def pointwise(
        self, x: np.ndarray, y: np.ndarray, heading: float | None = None, reverse: bool = False
    ) -> np.ndarray:
        """Margin (C, S) of every sample to reach, panel, walls, discs and bounds [m]; the
        footprint's heading is the path's tangent (turned half round when ``reverse``) unless
        ``heading`` [rad] is given."""
        return self._pointwise(x, y, self._heading(x, y, heading), reverse, self._inside(x, y))

    def _heading(self, x: np.ndarray, y: np.ndarray, heading: float | None) -> np.ndarray | None:
        """The footprint's heading at every sample [rad] (None when the heading is moot: a
        centred mount and a footprint covered by one centred disc)."""
        if self.mount is None and not self.offsets:
            return None
        if heading is None:  # along the path's tangent
            return np.arctan2(np.gradient(y, axis=1), np.gradient(x, axis=1))
        return np.full(x.shape, heading)

    def _inside(self, x: np.ndarray, y: np.ndarray) -> np.ndarray | None:
        """Whether each sample keeps inside [bounds] (None: no box)."""
        if self.inside is None:
            return None
        return self.inside(np.stack([x, y], axis=-1), BOUNDS_INSET)

    def _pointwise(
        self,
        x: np.ndarray,
        y: np.ndarray,
        psi: np.ndarray | None,
        reverse: bool,
        inside: np.ndarray | None,
    ) -> np.ndarray:
        """:meth:`pointwise` from the headings ``psi`` and the bounds mask ``inside``."""
        if psi is not None:
            c, sn = np.cos(psi + math.pi * reverse), np.sin(psi + math.pi * reverse)

        def placed(o: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
            """Base-frame point ``o`` at every sample [m]."""
            return x + c * o[0] - sn * o[1], y + sn * o[0] + c * o[1]

        mx, my = (x, y) if self.mount is None else placed(self.mount)
        d = np.sqrt((mx - self.handle[0]) ** 2 + (my - self.handle[1]) ** 2)
        margin = np.minimum(d - self.reach[0], self.reach[1] - d)
        # every covering disc at once: (discs, C, S), the same minimum as one disc at a time
        xs, ys = ([x], [y]) if self.centred else ([], [])
        for offset in self.offsets:
            px, py = placed(offset)
            xs.append(px)
            ys.append(py)
        if xs:
            margin = np.minimum(margin, self._clearance(np.stack(xs), np.stack(ys)).min(axis=0))
        if inside is not None:
            margin = np.where(inside, margin, -1.0)
        return margin

    def _clearance(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Margin of disc centres (x, y) to the panel, walls and obstacles [m]. The segments'
        distances stay squared up to their minimum (one square root, the same numbers)."""
        sq = np.full(x.shape, np.inf)
        for ax, ay, dx, dy in self.segments:  # point to segment [a, a + d]
            sq = np.minimum(sq, segment_distance_sq_xy(x, y, ax, ay, dx, dy))
        margin = np.sqrt(sq) - self.infl
        for cx, cy, r in self.discs:
            margin = np.minimum(margin, np.sqrt((x - cx) ** 2 + (y - cy) ** 2) - r)
        return margin

    def binding(self, path: np.ndarray) -> str:
        """The constraint that limits the worst margin of the base path ``path`` (S, 2), named by
        the scene keys that move it (for the failure message)."""
        x, y = path[None, :, 0], path[None, :, 1]
        d = np.hypot(x - self.handle[0], y - self.handle[1])
        reach = "the reach to the handle: [robot] reach and [door] handle_distance"
        named = [(float(np.minimum(d - self.reach[0], self.reach[1] - d).min()), reach)]
        for i, (ax, ay, dx, dy) in enumerate(self.segments):
            what = "the door panel: [door] width" if i == 0 else "the wall"
            gap = float((segment_distance_xy(x, y, ax, ay, dx, dy) - self.infl).min())
            named.append((gap, f"{what} and [robot] radius and safety_margin"))
        for i, (cx, cy, r) in enumerate(self.discs):
            gap = float((np.hypot(x - cx, y - cy) - r).min())
            named.append((gap, f"obstacles[{i}]: move or shrink it ([[obstacles]] center, radius)"))
        inside = self._inside(x, y)
        if inside is not None and not inside.all():
            named.append((-1.0, "[bounds]: the box is too tight for the base; widen x or y"))
        return min(named, key=lambda m: m[0])[1]

    def score(self, params: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(score, worst margin, end point) of each candidate: feasible ones rank by margin
        (capped) and length; the contact must be taken from the side of the held face (the start
        side of the closed door, unless another face is given)."""
        x, y = self.points(params)
        worst = self.margins(x, y)
        grasp = (x[:, 0] - self.hx) * self.normal[0] + (y[:, 0] - self.hy) * self.normal[1]
        worst = np.where(self.side * grasp > 0.0, worst, -1.0)
        length = np.sqrt(np.diff(x, axis=1) ** 2 + np.diff(y, axis=1) ** 2).sum(axis=1)
        s = np.where(worst >= 0.0, 1.0 + 10.0 * np.minimum(worst, 0.08) - 0.1 * length, worst)
        return s, worst, np.column_stack([x[:, -1], y[:, -1]])


def _straight_push(scene: Scene, scorer: _ArcScorer) -> tuple[np.ndarray, bool | None] | None:
    """A push along the doorway's axis (canonical frame: the closed panel along +x from the
    hinge), for a long footprint: at each door angle the base stands where its margin to reach,
    panel and walls is largest, heading straight through; None if some door angle has no
    feasible place; with it, whether the base backs through (an arm mounted at the back).
    How one pushes a door with a long base (and what the arc search, which turns the base
    with its path, rarely finds)."""
    side = scene.start_side
    w = scene.door.width
    advance = np.linspace(-1.6, 1.6, 97)  # [m] along the axis, toward the goal side
    heading = -side * 0.5 * math.pi
    best, best_worst = None, 0.0
    for off, reverse in itertools.product((0.0, -0.05, 0.05), scorer.orientations):
        x = np.full((advance.size, scorer.theta.size), 0.5 * w + off)
        y = np.broadcast_to(-side * advance[:, None], x.shape)
        m = scorer.pointwise(x, y, heading, reverse)  # (positions, door angles)
        # behind the panel: on the side its pushed (start-side) face looks at
        face = side * (-np.sin(scorer.theta) * x + np.cos(scorer.theta) * y)
        m = np.where(face > 0.0, m, -1.0)
        pick = _continuous_picks(m, max_rows=int(STRAIGHT_PUSH_STEP / (advance[1] - advance[0])))
        if pick is None:
            continue
        worst = float(m[pick, np.arange(m.shape[1])].min())
        if worst >= 0.0 and (best is None or worst > best_worst):
            best = np.column_stack([x[0], -side * advance[pick]])
            best_worst = worst
    return None if best is None else (best, scorer.reverse(best, heading))


def _continuous_picks(m: np.ndarray, max_rows: int, wanted: float = 0.03) -> np.ndarray | None:
    """Row per column of margins ``m`` (positions along a line, door angles): the best place at
    the first door angle, then at each next angle the place nearest the last one (not going
    back when it can go on) whose margin is at least ``wanted`` [m] (or half the best within
    reach); None when some column has no place with a positive margin within ``max_rows`` rows
    of the last pick (the base cannot jump: a place two metres on is no way to push)."""
    if np.any(m.max(axis=0) <= 0.0):
        return None
    rows = np.arange(m.shape[0])
    pick = [int(np.argmax(m[:, 0]))]
    for k in range(1, m.shape[1]):
        near = np.abs(rows - pick[-1]) <= max_rows
        best = float(m[near, k].max())
        if best <= 0.0:
            return None
        ok = near & (m[:, k] >= min(wanted, 0.5 * best))
        ahead = ok & (rows >= pick[-1])
        cands = rows[ahead] if ahead.any() else rows[ok]
        pick.append(int(cands[np.argmin(np.abs(cands - pick[-1]))]))
    return np.array(pick)


def _manipulation_arcs(
    scene: Scene,
    infl: float,
    reach_pad: float,
    inside: InBounds | None,
    samples: int = 24,
    count: int = 4,
    effort: float = 1.0,
    seed: int = 0,
    angles: tuple[float, float] | None = None,
    face: int | None = None,
    straight_push: bool = True,
) -> Iterator[tuple[np.ndarray, bool | None]]:
    """Up to ``count`` feasible base paths (samples, 2) while the door swings, best first, each
    with whether the base backs along it.

    A seeded random search over the six arc parameters, then rounds of local refinement of the
    best few mutually distinct candidates (their end points at least 0.4 m apart), maximising the
    worst margin; feasible candidates are ranked by margin (capped) and length. Several are kept
    because the approach or the exit path of the best one may be blocked. Everything is in
    hinge-relative polar coordinates, so the result moves with the scene. ``angles`` (from, to)
    [rad] is the part of the swing (default: closed to open) and ``face`` the sign of the held
    face's normal (default: the start side's), for one contact of a schedule with a switch.
    On a push door a footprint with off-centre covering discs first gets the straight push
    (:func:`_straight_push`) unless ``straight_push`` is False.
    """
    door, robot = scene.door, scene.robot
    if angles is None:
        theta = door.closed_angle + np.linspace(0.0, 1.0, samples) * door.swing
    else:
        theta = angles[0] + np.linspace(0.0, 1.0, samples) * (angles[1] - angles[0])
    rho_lo, rho_hi = infl, door.handle_distance + robot.r_max
    rng = np.random.default_rng(seed)
    scorer = _ArcScorer(scene, theta, infl, reach_pad, inside, face)
    if straight_push and scene.door_type == "push" and scorer.offsets and angles is None:
        straight = _straight_push(scene, scorer)
        if straight is not None:
            yield straight

    def search(
        lo: np.ndarray, hi: np.ndarray, refine: int, avoid: list[np.ndarray], keep: int
    ) -> list[tuple[float, float, np.ndarray]]:
        return _arc_search(scorer, rng, effort, (lo, hi), refine, avoid, keep)

    rho = [rho_lo] * 3, [rho_hi] * 3
    # first: beta > 0 throughout, the base on one side of the panel (the usual way to hold a
    # handle); |beta| > 90 deg keeps it on its own side of a door that opens less than 90 deg
    one_side = search(
        np.array(rho[0] + [math.radians(3.0)] * 3),
        np.array(rho[1] + [math.radians(177.0)] * 3),
        max(32, int(1024 * effort)),
        [],
        1,
    )
    yielded = False
    for _, w, arc in one_side:
        if w >= 0.0:
            yielded = True
            yield arc, scorer.reverse(arc)
    # then, only if the caller needs more (the approach or exit of the first is blocked, or it
    # does not exist), alternatives where beta may change sign (past the free edge, behind a
    # wide door); drawn after the first search, so the random stream is the same either way
    others = search(
        np.array(rho[0] + [math.radians(-177.0)] * 3),
        np.array(rho[1] + [math.radians(177.0)] * 3),
        max(16, int(384 * effort)),
        [arc[-1] for _, _, arc in one_side],
        count - 1,
    )
    others.sort(key=lambda f: -f[0])
    for _, w, arc in others:
        if w >= 0.0:
            yielded = True
            yield arc, scorer.reverse(arc)
    if not yielded:
        best_w, best_path = max(((w, arc) for _, w, arc in one_side + others), key=lambda c: c[0])
        raise PlanningError(
            "no collision-free way to hold the handle while the door swings was found for the "
            f"initial guess (best margin {best_w:+.3f} m); it is blocked by "
            f"{scorer.binding(best_path)}"
        )


def _arc_search(
    scorer: _ArcScorer,
    rng: np.random.Generator,
    effort: float,
    box: tuple[np.ndarray, np.ndarray],
    refine: int,
    avoid: list[np.ndarray],
    keep: int,
) -> list[tuple[float, float, np.ndarray]]:
    """(score, worst margin, path) of the best ``keep`` arc candidates within ``box`` (lower,
    upper parameters): a random pool drawn from ``rng``, then local refinement of the best
    mutually distinct ones (end points 0.4 m apart, and from those in ``avoid``)."""
    lo, hi = box
    u = rng.random((max(64, int(4096 * effort)), 6))
    u[:, :3] **= 2  # more candidates close to the hinge, where narrow doors need them
    cands = lo + (hi - lo) * u
    s, worst, ends = scorer.score(cands)
    picked: list[int] = []
    for i in np.argsort(-s):
        if len(picked) == keep:
            break
        taken = [ends[j] for j in picked] + avoid
        if all(np.linalg.norm(ends[i] - e) > 0.4 for e in taken):
            picked.append(int(i))
    out = []
    for i in picked:
        best, best_s, w = cands[i], float(s[i]), float(worst[i])
        for scale in (0.3, 0.1, 0.03, 0.01, 0.003):
            trial = np.clip(best + scale * (hi - lo) * rng.standard_normal((refine, 6)), lo, hi)
            ts, tw, _ = scorer.score(trial)
            if ts.max() > best_s:
                j = int(np.argmax(ts))
                best, best_s, w = trial[j], float(ts[j]), float(tw[j])
        out.append((best_s, w, scorer.path(best)))
    return out


def _free_path(
    scene: Scene,
    a: np.ndarray,
    b: np.ndarray,
    door_angle: float,
    infl: float,
    inside: InBounds | None,
    what: str,
) -> np.ndarray:
    """Shortest polyline from a to b avoiding inflated segments and discs (visibility graph)."""
    segs = _obstacle_segments(scene, door_angle)
    centers, radii = _discs(scene)

    def margin(p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Smallest distance of edge (p[i], q[i]) to an obstacle, less ``infl``; p, q (E, 2)."""
        p, q = p[:, None], q[:, None]  # against every segment and disc at once
        out = segments_distance(p, q, segs[None, :, 0], segs[None, :, 1]).min(axis=1) - infl
        if len(centers):
            to_discs = points_segments_distance(centers[None], p, q) - (radii + infl)
            out = np.minimum(out, to_discs.min(axis=1))
        return out

    if margin(a[None], b[None])[0] >= -0.02:
        return np.array([a, b])
    ring = np.linspace(0.0, 2.0 * np.pi, 12, endpoint=False)
    circle = np.stack([np.cos(ring), np.sin(ring)], axis=-1)
    nodes = [a, b]
    # around the hinge, the far jamb and the panel's free edge; not around the walls' far ends,
    # so the guess goes through the doorway, never around the wall
    for end in (segs[0, 1], segs[1, 0], segs[2, 1]):
        nodes.extend(end + (1.15 * infl + 0.02) * circle)
    for c, r in zip(centers, radii, strict=True):
        nodes.extend(c + (1.15 * (r + infl) + 0.02) * circle)
    # the middle of every gap between two obstacle ends (jamb to free edge, disc to wall end, ...)
    # and points across it: a narrow gap is only passable near its middle
    anchors = [segs[0, 1], segs[1, 0], segs[2, 1], *centers]
    for i, p in enumerate(anchors):
        for q in anchors[i + 1 :]:
            gap = q - p
            length = float(np.linalg.norm(gap))
            if 1e-9 < length < 2.0 * infl + 2.0:
                middle = 0.5 * (p + q)
                across = np.array([-gap[1], gap[0]]) / length
                nodes.extend(middle + k * across for k in (-1.0, -0.5, 0.0, 0.5, 1.0))
    door = scene.door
    e, n = np.array(door.direction(door.closed_angle)), np.array(door.normal)
    middle = np.array(door.hinge) + 0.5 * door.width * e
    for dist in (infl + 0.05, 0.8, 1.4):
        nodes.extend([middle + dist * n, middle - dist * n])
    pts = np.array(nodes)
    free = margin(pts, pts) >= 0.0
    if inside is not None:
        free &= inside(pts, 0.02)
    free[:2] = True
    pts = pts[free]
    m = len(pts)
    ii, jj = np.triu_indices(m, k=1)
    # the endpoints themselves may sit inside the buffer (grasp poses do): allow a small pad there
    pad = np.where((ii < 2) | (jj < 2), 0.02, 0.0)
    ok = margin(pts[ii], pts[jj]) >= -pad
    lengths = np.full((m, m), np.inf)  # the visibility graph, dense (m is a few dozen)
    lengths[ii[ok], jj[ok]] = np.hypot(*(pts[jj[ok]] - pts[ii[ok]]).T)
    lengths = np.minimum(lengths, lengths.T)
    dist = np.full(m, np.inf)  # Dijkstra from node 0 (a) to node 1 (b)
    prev = np.full(m, -1)
    open_ = np.ones(m, dtype=bool)
    dist[0] = 0.0
    while True:
        i = int(np.argmin(np.where(open_, dist, np.inf)))
        if not (open_[i] and np.isfinite(dist[i])) or i == 1:
            break
        open_[i] = False
        through = dist[i] + lengths[i]
        better = open_ & (through < dist)
        dist[better], prev[better] = through[better], i
    if not np.isfinite(dist[1]):
        raise PlanningError(
            f"no collision-free path found {what} through the doorway for the initial guess "
            f"(keeping {infl:.3f} m from walls, panel and obstacles); check that [bounds] and "
            "[[obstacles]] leave a way and that the door opens wide enough"
        )
    path = [1]
    while path[-1] != 0:
        path.append(int(prev[path[-1]]))
    return pts[path[::-1]]


def _length(poly: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(poly, axis=0), axis=1).sum())


def _resample(poly: np.ndarray, count: int) -> np.ndarray:
    """``count`` points spaced evenly by arc length along a polyline (ends kept)."""
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if cum[-1] <= 1e-12:
        return np.repeat(poly[:1], count, axis=0)
    # ease in and out so the guess starts and ends at rest
    s = 0.5 - 0.5 * np.cos(np.linspace(0.0, np.pi, count))
    target = s * cum[-1]
    return np.column_stack([np.interp(target, cum, poly[:, 0]), np.interp(target, cum, poly[:, 1])])


def _controls_from_states(scene: Scene, states: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Finite-difference controls for a guess, clipped to the limits."""
    r = scene.robot
    dt = np.diff(t)[:, None]
    d = np.diff(states, axis=0) / dt
    th = states[:-1, 2]
    fwd = np.cos(th) * d[:, 0] + np.sin(th) * d[:, 1]
    lat = -np.sin(th) * d[:, 0] + np.cos(th) * d[:, 1]
    w = np.clip(d[:, 2], -r.max_turn_rate, r.max_turn_rate)
    wd = np.clip(d[:, 3], -r.max_door_rate, r.max_door_rate)
    fwd = np.clip(fwd, -r.max_speed, r.max_speed)
    if r.drive == "unicycle":
        return np.column_stack([fwd, w, wd])
    lat = np.clip(lat, -r.max_speed, r.max_speed)
    return np.column_stack([fwd, lat, w, wd])
