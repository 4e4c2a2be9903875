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

import heapq
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .exceptions import PlanningError
from .geometry import points_segments_distance, rotate, segments_distance, wrap_angle
from .scene import Scene

GUESS_BUFFER = 0.04  # [m] extra clearance the guess keeps beyond R_base + d_s (at most)
InBounds = Callable[[np.ndarray, float], np.ndarray]  # (points (..., 2), inset [m]) -> mask
NOMINAL_SPEED_FRACTION = 0.6  # [-] fraction of the speed limits used to allocate time to phases


@dataclass(frozen=True)
class Guess:
    states: np.ndarray  # (N+1, 4)
    controls: np.ndarray  # (N, nu)
    t: np.ndarray  # (N+1,) [s]
    phases: tuple[int, int, int]  # intervals in approach, manipulate, exit (sum N)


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


def three_phase_guess(scene: Scene, effort: float = 1.0, seed: int = 0) -> Guess:
    """Collision-free approach / manipulate / exit guess (see module docstring).

    The geometry is worked out in the door's own frame (hinge at the origin, closed panel along
    +x) and mapped back, so a rotated and translated scene gets exactly the moved guess.
    ``effort`` scales the size of the random arc search (1 is thorough, ~0.15 s; the planner's
    first attempt uses 1/16) and ``seed`` seeds it (the planner's last fallback uses another).
    """
    world, robot = scene, scene.robot
    hinge, phi = np.array(scene.door.hinge), scene.door.closed_angle
    scene = world.transformed(-phi, tuple(-rotate(hinge, -phi)))  # canonical; bounds dropped

    def inside(p: np.ndarray, inset: float) -> np.ndarray:
        return _in_bounds(world, rotate(p, phi) + hinge, inset)

    door = scene.door
    # the guess keeps a buffer beyond R_base + d_s, smaller on doors with little slack (the
    # narrower of the doorway and the gap the open panel leaves to the far jamb)
    gap = door.width * min(1.0, math.sin(min(abs(door.swing), 0.5 * math.pi)))
    slack = 0.5 * gap - (robot.radius + robot.safety_margin)
    infl = robot.radius + robot.safety_margin + min(GUESS_BUFFER, 0.3 * slack)
    reach_pad = min(0.03, 0.25 * (robot.r_max - robot.r_min))
    start = np.array([scene.start.x, scene.start.y])
    goal = np.array([scene.goal.x, scene.goal.y])
    error: PlanningError | None = None
    found = None
    # with the guess's buffer first; a tight door: again with the bare planner margins
    for margins in ((infl, reach_pad), (robot.radius + robot.safety_margin, 0.0)):
        try:
            arcs = _manipulation_arcs(scene, *margins, inside, effort=effort, seed=seed)
        except PlanningError as exc:
            error = exc
            continue
        for arc in arcs:
            try:
                approach = _free_path(
                    scene,
                    start,
                    arc[0],
                    door.closed_angle,
                    margins[0],
                    inside,
                    "from the start to the handle of the closed door",
                )
                exit_path = _free_path(
                    scene,
                    arc[-1],
                    goal,
                    door.open_angle,
                    margins[0],
                    inside,
                    "from the open door to the goal",
                )
            except PlanningError as exc:
                error = exc
                continue
            found = approach, arc, exit_path
            break
        if found:
            break
    if found is None:
        assert error is not None
        raise error
    approach, arc, exit_path = found

    n, T = scene.planner.steps, scene.planner.duration
    frac = NOMINAL_SPEED_FRACTION
    t_app = _length(approach) / (frac * robot.max_speed)
    t_man = max(
        abs(door.swing) / (frac * robot.max_door_rate),
        _length(arc[:, :2]) / (frac * robot.max_speed),
    )
    t_exit = _length(exit_path) / (frac * robot.max_speed)
    need = (t_app + t_man + t_exit) * frac
    if need > T:
        raise PlanningError(
            f"the door needs at least about {need:.1f} s at full speed but [planner] duration = "
            f"{T:g} s; raise [planner] duration (and steps)"
        )
    times = np.array([t_app, t_man, t_exit]) + 1e-3
    counts = np.maximum(4, np.round(n * times / times.sum())).astype(int)
    counts[int(np.argmax(counts))] += n - counts.sum()
    n_app, n_man, n_exit = (int(c) for c in counts)

    pts_app = _resample(approach, n_app + 1)
    pts_exit = _resample(exit_path, n_exit + 1)
    s = np.linspace(0.0, 1.0, n_man + 1)
    arc_s = np.linspace(0.0, 1.0, len(arc))
    pts_man = np.column_stack([np.interp(s, arc_s, arc[:, 0]), np.interp(s, arc_s, arc[:, 1])])
    door_man = door.closed_angle + s * door.swing

    xy = rotate(np.vstack([pts_app, pts_man[1:], pts_exit[1:]]), phi) + hinge
    xy[0] = (world.start.x, world.start.y)
    door = world.door
    theta_door = np.concatenate(
        [
            np.full(n_app + 1, door.closed_angle),
            door_man[1:] + phi,
            np.full(n_exit, door.open_angle),
        ]
    )
    scene = world
    heading = _headings(scene, xy)
    states = np.column_stack([xy, heading, theta_door])
    t = np.linspace(0.0, T, n + 1)
    return Guess(states, _controls_from_states(scene, states, t), t, (n_app, n_man, n_exit))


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


def _arc_points(params: np.ndarray, theta: np.ndarray, side: int, hinge: np.ndarray) -> np.ndarray:
    """Base positions (C, S, 2) for candidates ``params`` (C, 6) = (rho0, rhom, rho1, beta0, ...).

    rho and beta are piecewise linear in the swing fraction through start, middle and end values.
    """
    s = np.linspace(0.0, 1.0, len(theta))
    w1 = np.clip(1.0 - 2.0 * s, 0.0, None)  # weight of the start value
    w3 = np.clip(2.0 * s - 1.0, 0.0, None)  # weight of the end value
    w2 = 1.0 - w1 - w3
    rho = params[:, 0:1] * w1 + params[:, 1:2] * w2 + params[:, 2:3] * w3
    beta = params[:, 3:4] * w1 + params[:, 4:5] * w2 + params[:, 5:6] * w3
    ang = theta[None, :] + side * beta
    return hinge + rho[..., None] * np.stack([np.cos(ang), np.sin(ang)], axis=-1)


def _arc_margin(
    scene: Scene, p: np.ndarray, theta: np.ndarray, infl: float, reach_pad: float, inside: InBounds
) -> np.ndarray:
    """Worst margin (C,) of each candidate path p (C, S, 2) to reach, panel, walls, discs, box."""
    door, robot = scene.door, scene.robot
    hinge = np.array(door.hinge)
    dirs = np.stack([np.cos(theta), np.sin(theta)], -1)  # (S, 2)
    d = np.linalg.norm(p - (hinge + door.handle_distance * dirs)[None], axis=-1)
    margin = np.minimum(d - (robot.r_min + reach_pad), (robot.r_max - reach_pad) - d)
    edge = hinge + door.width * dirs
    margin = np.minimum(margin, points_segments_distance(p, hinge, edge[None]) - infl)
    for a, b in scene.wall_segments:
        margin = np.minimum(margin, points_segments_distance(p, np.array(a), np.array(b)) - infl)
    centers, radii = _discs(scene)
    for c, r in zip(centers, radii, strict=True):
        margin = np.minimum(margin, np.linalg.norm(p - c, axis=-1) - (r + infl))
    margin = np.where(inside(p, 0.02), margin, -1.0)
    return margin.min(axis=1)


def _manipulation_arcs(
    scene: Scene,
    infl: float,
    reach_pad: float,
    inside: InBounds,
    samples: int = 24,
    count: int = 4,
    effort: float = 1.0,
    seed: int = 0,
) -> list[np.ndarray]:
    """Up to ``count`` feasible base paths (samples, 2) while the door swings, best first.

    A seeded random search over the six arc parameters, then rounds of local refinement of the
    best few mutually distinct candidates (their end points at least 0.4 m apart), maximising the
    worst margin; feasible candidates are ranked by margin (capped) and length. Several are kept
    because the approach or the exit path of the best one may be blocked. Everything is in
    hinge-relative polar coordinates, so the result moves with the scene.
    """
    door, robot = scene.door, scene.robot
    hinge = np.array(door.hinge)
    theta = door.closed_angle + np.linspace(0.0, 1.0, samples) * door.swing
    rho_lo, rho_hi = infl, door.handle_distance + robot.r_max
    rng = np.random.default_rng(seed)
    normal = np.array([-math.sin(door.closed_angle), math.cos(door.closed_angle)])

    def score(params: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p = _arc_points(params, theta, scene.start_side, hinge)
        worst = _arc_margin(scene, p, theta, infl, reach_pad, inside)
        # the grasp must be taken from the start's side of the closed door
        worst = np.where(scene.start_side * ((p[:, 0] - hinge) @ normal) > 0.0, worst, -1.0)
        length = np.linalg.norm(np.diff(p, axis=1), axis=-1).sum(axis=1)
        s = np.where(worst >= 0.0, 1.0 + 10.0 * np.minimum(worst, 0.08) - 0.1 * length, worst)
        return s, worst, p[:, -1]

    def search(
        lo: np.ndarray, hi: np.ndarray, refine: int, avoid: list[np.ndarray], keep: int
    ) -> list[tuple[float, float, np.ndarray]]:
        """Random pool, then local refinement of the best ``keep`` distinct candidates."""
        u = rng.random((max(64, int(4096 * effort)), 6))
        u[:, :3] **= 2  # more candidates close to the hinge, where narrow doors need them
        cands = lo + (hi - lo) * u
        s, worst, ends = score(cands)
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
                ts, tw, _ = score(trial)
                if ts.max() > best_s:
                    j = int(np.argmax(ts))
                    best, best_s, w = trial[j], float(ts[j]), float(tw[j])
            out.append((best_s, w, _arc_points(best[None], theta, scene.start_side, hinge)[0]))
        return out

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
    # then alternatives where beta may change sign (past the free edge, behind a wide door)
    others = search(
        np.array(rho[0] + [math.radians(-177.0)] * 3),
        np.array(rho[1] + [math.radians(177.0)] * 3),
        max(16, int(384 * effort)),
        [arc[-1] for _, _, arc in one_side],
        count - 1,
    )
    others.sort(key=lambda f: -f[0])
    best_w = max(w for _, w, _ in one_side + others)
    found = [arc for _, w, arc in one_side + others if w >= 0.0]
    if not found:
        raise PlanningError(
            "no collision-free way to hold the handle while the door swings was found for the "
            f"initial guess (best margin {best_w:+.3f} m to reach, panel, walls, obstacles or "
            "bounds); check [robot] reach and radius, [door] handle_distance and width"
        )
    return found


def _free_path(
    scene: Scene,
    a: np.ndarray,
    b: np.ndarray,
    door_angle: float,
    infl: float,
    inside: InBounds,
    what: str,
) -> np.ndarray:
    """Shortest polyline from a to b avoiding inflated segments and discs (visibility graph)."""
    segs = _obstacle_segments(scene, door_angle)
    centers, radii = _discs(scene)

    def clear(p: np.ndarray, q: np.ndarray, pad: float) -> np.ndarray:
        """Edge (p[i], q[i]) keeps ``infl - pad`` from every obstacle; p, q (E, 2)."""
        ok = np.ones(len(p), dtype=bool)
        for s0, s1 in segs:
            ok &= segments_distance(p, q, s0[None], s1[None]) >= infl - pad
        for c, r in zip(centers, radii, strict=True):
            ok &= points_segments_distance(c[None], p, q) >= r + infl - pad
        return ok

    if clear(a[None], b[None], 0.02)[0]:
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
    free = clear(pts, pts, 0.0) & inside(pts, 0.02)
    free[:2] = True
    pts = pts[free]
    m = len(pts)
    ii, jj = np.triu_indices(m, k=1)
    # the endpoints themselves may sit inside the buffer (grasp poses do): allow a small pad there
    pad = np.where((ii < 2) | (jj < 2), 0.02, 0.0)
    ok = clear(pts[ii], pts[jj], 0.0) | (clear(pts[ii], pts[jj], 0.02) & (pad > 0))
    adj: list[list[tuple[int, float]]] = [[] for _ in range(m)]
    for i, j in zip(ii[ok], jj[ok], strict=True):
        w = float(np.linalg.norm(pts[i] - pts[j]))
        adj[i].append((j, w))
        adj[j].append((i, w))
    dist = np.full(m, np.inf)
    prev = np.full(m, -1)
    dist[0] = 0.0
    heap = [(0.0, 0)]
    while heap:
        dcur, i = heapq.heappop(heap)
        if i == 1:
            break
        if dcur > dist[i]:
            continue
        for j, w in adj[i]:
            if dcur + w < dist[j]:
                dist[j], prev[j] = dcur + w, i
                heapq.heappush(heap, (dcur + w, j))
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


def _headings(scene: Scene, xy: np.ndarray) -> np.ndarray:
    """Heading per knot: along the motion (forward or reversed, whichever turns less)."""
    n1 = len(xy)
    heading = np.empty(n1)
    heading[0] = scene.start.heading
    if scene.robot.drive == "omni":
        goal = unwrap_near(scene.goal.heading, scene.start.heading)
        return scene.start.heading + np.linspace(0.0, 1.0, n1) * (goal - scene.start.heading)
    for k in range(1, n1):
        step = xy[min(k, n1 - 1)] - xy[k - 1]
        if np.linalg.norm(step) < 1e-6:
            heading[k] = heading[k - 1]
            continue
        fwd = math.atan2(step[1], step[0])
        cands = [unwrap_near(fwd, heading[k - 1]), unwrap_near(fwd + math.pi, heading[k - 1])]
        heading[k] = min(cands, key=lambda h: abs(h - heading[k - 1]))
    return heading


def unwrap_near(angle: float, reference: float) -> float:
    """``angle`` shifted by a multiple of 2*pi to lie within pi of ``reference``."""
    return reference + float(wrap_angle(angle - reference))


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
