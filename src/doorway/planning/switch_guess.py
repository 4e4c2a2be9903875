"""The initial guess of a pull with a contact switch: pull part-way, let go, go round, open on.

A pull door swings toward the robot, so the start-side face it pulls turns away from the
doorway; holding that face to the end of the swing needs room beside the open panel (the pocket
between it and the wall). The switch guess needs less (docs/formulation.md, "contact switch"):

1. *approach* the start-side handle of the closed door (a collision-free polyline);
2. *pull* it from closed to ``fraction`` of the swing, the base on the start-side face's side
   (an arc of :func:`doorway.planning.guess._manipulation_arcs` over that part of the swing);
3. *release*: the base stands still while the gripper lets go;
4. *transit* round the panel's free edge to the goal-side face (the door still);
5. *open on* from the goal-side face to the open angle (another arc, the base on that face's
   side), grasping its handle or pushing the face (``mode``);
6. *release* again and *exit* round the open panel to the goal.

The pieces are worked out in the door's frame, as the three-phase guess's, and become one
:class:`~doorway.planning.guess.Guess` with two :class:`~doorway.planning.guess.GuessContact`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import PlanningError
from ..geometry import rotate
from ..kinematics import unwrap_near
from ..scene import Scene
from .formulation import REACH_TIME, RELEASE_TIME
from .guess import (
    DOOR_PHASE_SLACK,
    NOMINAL_SPEED_FRACTION,
    Guess,
    GuessContact,
    _controls_from_states,
    _drive_and_turn,
    _free_path,
    _length,
    _manipulation_arcs,
    _path_headings,
    _resample,
    _segment_headings,
    _tangent,
    arc_points,
    route_margins,
)

SWITCH_FRACTIONS = (0.7, 0.55)  # [-] parts of the swing pulled before the switch, tried in order
SWITCH_DOOR_RATE = 0.5  # [-] each swing of a switch gets at least the time at this fraction of
# the door's rate limit


@dataclass(frozen=True)
class _SwitchRoute:
    """The switch guess's way in the door's frame (see the module docstring)."""

    approach: np.ndarray  # (k, 2) polyline to the start-side handle [m]
    pull: np.ndarray  # (m, 2) base positions while the door swings to the switch angle [m]
    pull_reverse: bool | None  # the base backs along the pull arc (None: either way)
    transit: np.ndarray  # (j, 2) polyline round the free edge [m]
    push: np.ndarray  # (m, 2) base positions while the door swings on to open [m]
    push_reverse: bool | None
    exit: np.ndarray  # (i, 2) polyline to the goal [m]


def switch_guess(
    scene: Scene, effort: float = 1.0, seed: int = 0, fraction: float = 0.5, mode: str = "grasp"
) -> Guess:
    """A guess that pulls the start-side handle to ``fraction`` of the swing, lets go, goes
    round the free edge and opens the door on from its goal-side face (``mode`` "grasp": by its
    handle; "push": pushing the face). Raises PlanningError when a piece has no way."""
    world = scene
    hinge, phi = np.array(world.door.hinge), world.door.closed_angle
    canon = world.transformed(-phi, tuple(-rotate(hinge, -phi)))  # canonical; bounds dropped
    switch = canon.door.closed_angle + fraction * canon.door.swing
    route = _switch_route(world, canon, switch, effort, seed)
    n, T = world.planner.steps, world.planner.duration
    counts = _counts(world, canon, route, switch, n, T / n)
    xy, heading, door = _knots(world, canon, route, switch, counts)
    xy = rotate(xy, phi) + hinge
    xy[0] = (world.start.x, world.start.y)
    heading = heading + phi
    heading[0] = world.start.heading
    states = np.column_stack([xy, heading, door + phi])
    t = np.linspace(0.0, T, n + 1)
    n_app, n_pull, n_hold, n_transit, n_push, _, _ = counts
    k_pull_end = n_app + n_pull
    k_push = k_pull_end + n_hold + n_transit
    contacts = (
        GuessContact(n_app, k_pull_end, "grasp", "start_side", n_hold),
        GuessContact(k_push, k_push + n_push, mode, "goal_side", n_hold),
    )
    phases = (n_app, k_push + n_push - n_app, n - k_push - n_push)
    return Guess(states, _controls_from_states(world, states, t), t, phases, n_hold, contacts)


def _switch_route(
    world: Scene, scene: Scene, switch: float, effort: float, seed: int
) -> _SwitchRoute:
    """The first pull arc, transit and opening arc that join without collision (``scene`` is
    ``world`` in the door's frame); with the guess's buffer first, then the bare margins."""
    robot, door = world.robot, scene.door
    inside, infl, reach_pad = route_margins(world, scene)
    start = np.array([scene.start.x, scene.start.y])
    goal = np.array([scene.goal.x, scene.goal.y])
    side = scene.start_side
    error: PlanningError | None = None
    for margin, pad in ((infl, reach_pad), (robot.clearance_radius, 0.0)):
        try:
            pulls = _manipulation_arcs(
                scene, margin, pad, inside, effort=effort, seed=seed,
                angles=(door.closed_angle, switch), face=side,
            )  # fmt: skip
            pushes: list | None = None  # searched once, when a pull's approach is free
            for pull, pull_rev in pulls:
                try:
                    approach = _free_path(
                        scene, start, pull[0], door.closed_angle, margin, inside,
                        "from the start to the handle of the closed door",
                    )  # fmt: skip
                except PlanningError as exc:
                    error = exc
                    continue
                if pushes is None:
                    pushes = list(
                        _manipulation_arcs(
                            scene,
                            margin,
                            pad,
                            inside,
                            effort=effort,
                            seed=seed + 1,
                            angles=(switch, door.open_angle),
                            face=-side,
                        )
                    )
                for push, push_rev in pushes:
                    try:
                        transit = _free_path(
                            scene, pull[-1], push[0], switch, margin, inside,
                            "round the free edge of the part-open door",
                        )  # fmt: skip
                        exit_path = _free_path(
                            scene, push[-1], goal, door.open_angle, margin, inside,
                            "from the open door to the goal",
                        )  # fmt: skip
                    except PlanningError as exc:
                        error = exc
                        continue
                    return _SwitchRoute(approach, pull, pull_rev, transit, push, push_rev,
                                        exit_path)  # fmt: skip
        except PlanningError as exc:
            error = exc
    assert error is not None
    raise error


def _counts(
    world: Scene, scene: Scene, route: _SwitchRoute, switch: float, n: int, step: float
) -> tuple[int, int, int, int, int, int, int]:
    """Steps of (approach, pull, release, transit, opening on, release, exit): the releases
    RELEASE_TIME each, the approach and the transit at least REACH_TIME (the arm reaches the
    next contact from stowed), each swing at least DOOR_PHASE_SLACK times its time at the door's
    rate limit, the rest in proportion to the pieces' times at nominal speed. Raises
    PlanningError when the horizon is too short."""
    robot, door = world.robot, scene.door
    v = NOMINAL_SPEED_FRACTION * robot.max_speed
    w_door = NOMINAL_SPEED_FRACTION * robot.max_door_rate
    swings = (abs(switch - door.closed_angle), abs(door.open_angle - switch))
    n_hold = math.ceil(RELEASE_TIME / step - 1e-9)
    reach = math.ceil(REACH_TIME / step - 1e-9)
    # each swing at least 4 steps and its time at SWITCH_DOOR_RATE of the door's rate limit: a
    # door swung on faster lagged its plan in physics (the clock paused 13 s on a 1 s swing)
    door_steps = [
        max(4, math.ceil(DOOR_PHASE_SLACK * a / (SWITCH_DOOR_RATE * robot.max_door_rate) / step))
        for a in swings
    ]
    # and every piece at least the steps it needs at the limits (a squeezed transit or exit
    # left the guess's knots too far apart for the base to join them)
    fast = [
        math.ceil(_full_speed_time(world, poly) / step - 1e-9)
        for poly in (route.approach, route.pull, route.transit, route.push, route.exit)
    ]
    least = np.maximum([reach, door_steps[0], reach, door_steps[1], 2], fast)
    times = np.array(
        [
            _length(route.approach) / v,
            max(swings[0] / w_door, _length(route.pull) / v),
            _length(route.transit) / v + REACH_TIME,
            max(swings[1] / w_door, _length(route.push) / v),
            _length(route.exit) / v,
        ]
    )
    free = n - 2 * n_hold
    if least.sum() > free:
        raise PlanningError(
            f"a pull with a contact switch needs at least {(least.sum() + 2 * n_hold) * step:.1f} "
            f"s, but [planner] duration = {n * step:g} s; raise [planner] duration (and steps)"
        )
    counts = np.maximum(least, np.floor(free * times / times.sum())).astype(int)
    while counts.sum() > free:  # take from the longest piece above its least
        i = int(np.argmax(np.where(counts > least, counts, -1)))
        counts[i] -= 1
    counts[int(np.argmax(times / np.maximum(counts, 1)))] += free - counts.sum()
    a, p, tr, q, e = (int(c) for c in counts)
    return a, p, n_hold, tr, q, n_hold, e


def _full_speed_time(world: Scene, poly: np.ndarray) -> float:
    """Time to follow ``poly`` at the speed limit [s], a unicycle turning in place at its
    corners at the turn-rate limit (the turns onto it and off it not counted)."""
    robot = world.robot
    heads = _segment_headings(poly, 0.0)
    turns = float(np.abs(np.diff(heads)).sum()) if robot.drive == "unicycle" else 0.0
    return _length(poly) / robot.max_speed + turns / robot.max_turn_rate


def _knots(
    world: Scene, scene: Scene, route: _SwitchRoute, switch: float, counts
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Base positions (N+1, 2), headings (N+1,) and door angles (N+1,) in the door's frame."""
    robot, door = world.robot, scene.door
    n_app, n_pull, n_hold, n_transit, n_push, _, n_exit = counts
    h_start = world.start.heading - world.door.closed_angle
    h_goal = unwrap_near(world.goal.heading - world.door.closed_angle, h_start)
    pull = arc_points(route.pull, n_pull)
    push = arc_points(route.push, n_push)
    frac = NOMINAL_SPEED_FRACTION
    rates = (frac * robot.max_speed, frac * robot.max_turn_rate)
    if robot.drive == "unicycle":
        h_app = _segment_headings(route.approach, h_start)
        h_pull = _path_headings(pull, _arc_heading(pull, route.pull_reverse, h_app, h_start))
        pts_app, hd_app = _drive_and_turn(route.approach, h_start, h_app, h_pull[0], n_app, rates)
        h_tr = _segment_headings(route.transit, h_pull[-1])
        h_push = _path_headings(push, _arc_heading(push, route.push_reverse, h_tr, h_pull[-1]))
        pts_tr, hd_tr = _drive_and_turn(
            route.transit, h_pull[-1], h_tr, h_push[0], n_transit, rates
        )
        h_exit = _segment_headings(route.exit, h_push[-1])
        pts_exit, hd_exit = _drive_and_turn(route.exit, h_push[-1], h_exit, h_goal, n_exit, rates)
    else:
        pts_app = _resample(route.approach, n_app + 1)
        pts_tr = _resample(route.transit, n_transit + 1)
        pts_exit = _resample(route.exit, n_exit + 1)
        moving = n_app + n_pull + n_transit + n_push + n_exit  # the steps the base may turn on
        hs = h_start + np.linspace(0.0, 1.0, moving + 1) * (h_goal - h_start)
        cuts = np.cumsum([n_app, n_pull, n_transit, n_push])
        hd_app, h_pull, hd_tr, h_push, hd_exit = (
            hs[a : b + 1] for a, b in zip([0, *cuts], [*cuts, moving], strict=True)
        )
    hold = np.zeros(n_hold)
    xy = np.vstack(
        [
            pts_app,
            pull[1:],
            np.repeat(pull[-1:], n_hold, axis=0),
            pts_tr[1:],
            push[1:],
            np.repeat(push[-1:], n_hold, axis=0),
            pts_exit[1:],
        ]
    )
    heading = np.concatenate(
        [hd_app, h_pull[1:], hold + h_pull[-1], hd_tr[1:], h_push[1:], hold + h_push[-1],
         hd_exit[1:]]
    )  # fmt: skip
    s_pull, s_push = np.linspace(0.0, 1.0, n_pull + 1), np.linspace(0.0, 1.0, n_push + 1)
    closed, opened = door.closed_angle, door.open_angle
    angles = np.concatenate(
        [
            np.full(n_app + 1, closed),
            closed + s_pull[1:] * (switch - closed),
            np.full(n_hold + n_transit, switch),
            switch + s_push[1:] * (opened - switch),
            np.full(n_hold + n_exit, opened),
        ]
    )
    return xy, heading, angles


def _arc_heading(pts: np.ndarray, reverse: bool | None, before: np.ndarray, h: float) -> float:
    """The heading the base takes onto an arc: along its tangent (backing when ``reverse``),
    the way nearer the heading it arrives with (the last of ``before``, else ``h``)."""
    h_in = float(before[-1]) if before.size else h
    tangent = _tangent(pts)
    if tangent is None or reverse is None:
        return h_in
    return unwrap_near(tangent + math.pi * reverse, h_in)
