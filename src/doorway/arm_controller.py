"""Arm controller: differential inverse kinematics with Pink on the whole mobile manipulator.

One quadratic program per control step (paper Sec. 3, eq. "Differential Inverse Kinematics"):

* the base where localisation puts it: it is driven by the base tracker, not by the IK, so the
  QP is over the arm's joints (:meth:`ArmController._solve`) with the base's velocity zero;
* an end-effector task on the grip point whose target the simulation sets (pre-grasp pose, the
  handle, or nothing when the arm is stowed);
* a posture task towards a reference arm posture (regularisation, and the stow target);
* joint position and velocity limits (UR10 numbers), as the QP's box bounds;
* barriers: :class:`ArmSelfCollisionBarrier` (a Pink ``SelfCollisionBarrier``) on the
  arm-versus-base capsule pairs of :func:`doorway.manipulator.pinocchio_models`, and
  :class:`WallBarrier` (below) keeping points along the arm off the walls (boxes) and the door
  panel (a capsule).

The arm part of the IK configuration is integrated from step to step; it is the joint-position
target of the MuJoCo position servos. The base part is reset to the measured pose every step.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pink
import pinocchio as pin
import qpsolvers
from pink.barriers import Barrier, SelfCollisionBarrier
from pink.exceptions import PinkError
from pink.limits import ConfigurationLimit
from pink.tasks import FrameTask, PostureTask
from qpsolvers.exceptions import QPError

from .kinematics import unwrap_near
from .manipulator import GRIP_FRAME, HUSKY_UR10, READY, Manipulator, pinocchio_models
from .robots import reach_posture
from .scene import Scene

Point2 = tuple[float, float]


@dataclass(frozen=True)
class ArmSettings:
    """Weights and gains of the IK problem."""

    position_cost: float = 1.0  # [cost/m] end-effector position
    orientation_cost: float = 0.3  # [cost/rad] end-effector tilt and roll about the approach
    yaw_cost: float = 0.3  # [cost/rad] end-effector yaw about the vertical (approach angle)
    posture_cost: float = 0.02  # [cost/rad] posture regularisation while reaching
    branch_cost: float = 1.0  # [cost/rad] shoulder pan, lift and elbow drawn to the reach
    # posture of the planner's reach band while the gripper is far from its target (it fades
    # to ``posture_cost`` over the last ``branch_fade`` so that the grasp itself is precise)
    branch_fade: tuple[float, float] = (0.03, 0.25)  # [m] grip-to-target distances of the fade
    shoulder_lift_range: tuple[float, float] = (-2.7, -0.4)  # [rad] the IK keeps the upper arm
    # raised, at least 25 deg above level (-pi/2: vertical, -pi: level towards the gripper): the
    # branch of the reach band, not the one that lowers the upper arm level with the shoulder
    # and folds the elbow into the panel
    stow_cost: float = 1.0  # [cost/rad] posture task when the arm is stowed
    task_gain: float = 1.0  # [-] fraction of the task error corrected per step
    damping: float = 1e-6  # [-] Tikhonov damping of the QP
    self_collision_pairs: int = 3  # [-] closest arm-base pairs handed to the barrier
    self_collision_distance: float = 0.03  # [m] least arm-base distance kept
    wall_distance: float = 0.03  # [m] least distance from arm surfaces to walls and panel
    barrier_gain: float = 2.0  # [1/s] class-K gain of the barriers
    # [1/s] the same while the hand holds or pushes the door. The door then carries the hand, and
    # a barrier lets an arm point close on a wall or the panel at most ``gain * h``: at 2/s the
    # IK's arm fell 5-14 cm behind the held handle near the panel (a point 5 cm off may close
    # at only 10 cm/s, the handle moves at up to 30), and the servos pulled the grasp with
    # 100-430 N (p95) on 7 of 60 scenes of ``bench --simulate``, against 15-100 N at 10/s
    held_barrier_gain: float = 10.0
    solver: str = "daqp"  # qpsolvers backend


# Points along the arm kept off the walls: (frame, offset in the frame [m], radius [m], also kept
# off the door panel?, with the common ``wall_distance`` margin?), from the arm's collision
# capsules (both ends and the middle of each, :func:`wall_points`). The hand (wrist_3, palm,
# fingertips) is kept off the walls but not off the panel it holds, and the fingertips (the grip
# point, the fingers' half-span around it) have no margin beyond their size: they hold handles
# a few centimetres from the far jamb.
WallPoint = tuple[str, tuple[float, float, float], float, bool, bool]
_HAND_LINKS = ("wrist_3_link", "gripper")
_FINGERTIPS: WallPoint = (GRIP_FRAME, (0.0, 0.0, 0.0), 0.045, False, False)
_PALM: WallPoint = ("gripper", (0.0, 0.0, 0.03), 0.07, False, True)


def wall_points(robot: Manipulator) -> tuple[WallPoint, ...]:
    """The barrier's points on ``robot``'s arm; the hand's points are last."""
    body: list[WallPoint] = []
    hand: list[WallPoint] = []
    for link in robot.links():
        on_hand = link.name in _HAND_LINKS
        for c in link.capsules:
            ends = np.array([c.start, c.end], dtype=float)
            for p in (ends[0], ends.mean(axis=0), ends[1]):
                point = (link.name, tuple(float(v) for v in p), c.radius, not on_hand, True)
                (hand if on_hand else body).append(point)
    return (*body, *hand, _PALM, _FINGERTIPS)


def joint_columns(model) -> np.ndarray:
    """(njoints, nv) bool: the velocity columns that move joint j's body (its support)."""
    masks = np.zeros((model.njoints, model.nv), dtype=bool)
    for j in range(1, model.njoints):
        for k in model.supports[j]:
            if k:
                joint = model.joints[k]
                masks[j, joint.idx_v : joint.idx_v + joint.nv] = True
    return masks


def point_rows(data, points: np.ndarray, normals: np.ndarray, columns: np.ndarray) -> np.ndarray:
    """Rows (P, nv): the rate of ``normals`` . (velocity of ``points``) per joint velocity,
    points (P, 3) [m] and unit normals (P, 3) in the world, ``columns`` (P, nv) each point's
    body's :func:`joint_columns`.

    From the kinematic Jacobian ``data.J`` (WORLD: the twist (v, w) at the world's origin,
    filled by ``computeJointJacobians``): a point p moves at v + w x p, so n . (v + w x p) =
    n . v + (p x n) . w, one product for all the points instead of a Jacobian per body."""
    px, py, pz = points.T
    nx, ny, nz = normals.T
    weights = np.stack(
        [nx, ny, nz, py * nz - pz * ny, pz * nx - px * nz, px * ny - py * nx], axis=1
    )
    return (weights @ data.J) * columns


class _NoSafeDisplacement:
    """Barriers without Pink's safe-displacement cost: their QP objective term is zero.

    (Pink's base class would still compute and cache the Jacobian for it, and compare
    configurations twice per step; with a zero gain that is all the term does.) The linear
    class-K function is the default one of Pink's barriers.
    """

    def compute_qp_objective(self, configuration) -> tuple[np.ndarray, np.ndarray]:
        nv = configuration.model.nv
        return np.zeros((nv, nv)), np.zeros(nv)

    def compute_qp_inequalities(
        self, configuration, dt: float = 1e-3
    ) -> tuple[np.ndarray, np.ndarray]:
        """Pink's inequalities ``-J dq / dt <= gain h`` with the identity class-K function,
        computed once per call (no cache lookups)."""
        return -self.compute_jacobian(configuration) / dt, self.gain * self.compute_barrier(
            configuration
        )


class ArmSelfCollisionBarrier(_NoSafeDisplacement, SelfCollisionBarrier):
    """Pink's self-collision barrier on the arm-versus-base pairs, without the safe-displacement
    cost (which acts as a heavy damping on every task): h_i = distance of the i-th closest
    capsule pair - d_min >= 0.

    The closest pairs are chosen once for the values and the rows alike, and a row is the
    rate at which the pair's nearest points p1, p2 separate along their unit offset n: n .
    (velocity of p1) - n . (velocity of p2), both from the one kinematic Jacobian
    (:func:`point_rows`). Pink's own computes the same with a Jacobian per body and more
    Python per pair (a third of the IK's time on the examples, 2026-12-24)."""

    _columns = None  # (collision model, (pairs, nv) columns of each pair's first and second)

    def _closest_pairs(self, configuration) -> tuple[np.ndarray, np.ndarray]:
        """Indices of the ``dim`` closest collision pairs and their distances [m]."""
        results = configuration.collision_data.distanceResults
        distances = np.array([r.min_distance for r in results])
        if self.dim < len(distances):
            pairs = np.argpartition(distances, self.dim - 1)[: self.dim]
        else:
            pairs = np.arange(len(distances))
        return pairs, distances[pairs]

    def compute_barrier(self, configuration) -> np.ndarray:
        return self._closest_pairs(configuration)[1] - self.d_min

    def compute_jacobian(self, configuration) -> np.ndarray:
        return self._rows(configuration, self._closest_pairs(configuration)[0])

    def compute_qp_inequalities(
        self, configuration, dt: float = 1e-3
    ) -> tuple[np.ndarray, np.ndarray]:
        """``-J dq / dt <= gain h``, the closest pairs found once for both."""
        pairs, distances = self._closest_pairs(configuration)
        return -self._rows(configuration, pairs) / dt, self.gain * (distances - self.d_min)

    def _rows(self, configuration, pairs: np.ndarray) -> np.ndarray:
        """The Jacobian's rows of the collision pairs ``pairs``: each pair's two nearest
        points, the first's row minus the second's (:func:`point_rows`)."""
        model, data = configuration.model, configuration.data
        geometry = configuration.collision_model
        if self._columns is None or self._columns[0] is not geometry:
            columns = joint_columns(model)
            objects = geometry.geometryObjects
            self._columns = (
                geometry,
                columns[[objects[p.first].parentJoint for p in geometry.collisionPairs]],
                columns[[objects[p.second].parentJoint for p in geometry.collisionPairs]],
            )
        results = configuration.collision_data.distanceResults
        chosen = [results[int(k)] for k in pairs]
        m = len(chosen)
        points = np.array(
            [r.getNearestPoint1() for r in chosen] + [r.getNearestPoint2() for r in chosen]
        ).reshape(2 * m, 3)
        first, second = points[:m], points[m:]
        gap = first - second
        size = np.sqrt(np.einsum("pk,pk->p", gap, gap))
        # touching (the points equal to 1e-8 m + 1e-5 of their size, as Pink's test): no
        # direction to separate along, a zero row
        apart = (np.abs(gap) > 1e-8 + 1e-5 * np.abs(second)).any(axis=1)
        n = gap * (apart / np.maximum(size, 1e-300))[:, None]
        _, on_first, on_second = self._columns
        columns = np.concatenate([on_first[pairs], on_second[pairs]])
        both = point_rows(data, points, np.concatenate([n, n]), columns)
        rows = np.zeros((self.dim, model.nv))
        rows[:m] = both[:m] - both[m:]
        return rows if np.isfinite(rows).all() else np.nan_to_num(rows)


class WallBarrier(_NoSafeDisplacement, Barrier):
    """Pink barrier h_j = (planar distance of arm point j to the nearest wall or panel) - radius
    - margin >= 0.

    The walls are the world's two boxes (full height, flat at the jambs); the door panel is a
    capsule round its mid-plane at each of the angles last given to :meth:`set_door_angle`
    (where it is and where the arm is taking it: the nearer counts); walls and panel are
    vertical, so the distance is planar.

    The panel and the base move on their own (a door the hand does not hold turns, the tracker
    drives the base), so each row's rate gets their share, from :meth:`set_motion`: with it, the
    QP's condition is the time-varying barrier's ``dh/dt = J dq/dt + dh/dt|panel, base >= -gain
    h``. Without it a released door coasting at 0.3 rad/s ran into the fingers, and grasps
    reached for behind a driving base never closed (docs/simulation.md). Rows of points the arm
    cannot move (on the shoulder's pan axis) keep the plain bound: the base's share there would
    be a condition on the base, which the IK does not command, and could leave the QP without
    a solution.
    """

    def __init__(
        self,
        scene: Scene,
        model,
        robot: Manipulator,
        margin: float,
        gain: float,
        half_thickness: float,
        panel_half_thickness: float,
    ) -> None:
        points = wall_points(robot)
        super().__init__(dim=len(points), gain=gain, safe_displacement_gain=0.0)
        self.n_hand = sum(1 for p in points if not p[3])
        walls = np.array(scene.wall_segments, dtype=float)  # (W, 2, 2) [m] start, end
        self._wall_start = walls[:, 0]
        self._wall_dir = walls[:, 1] - walls[:, 0]  # (W, 2) [m] start to end
        self.hinge = np.array(scene.door.hinge)
        self.width = scene.door.width
        self.half_thickness = half_thickness
        self.panel_half_thickness = panel_half_thickness
        ids = [model.getFrameId(p[0]) for p in points]
        self.frames = list(dict.fromkeys(ids))  # the distinct frames, in the points' order
        self.frame_of = np.array([self.frames.index(f) for f in ids])  # (P,) into self.frames
        # (P, nv) the joint velocities that move each point (its frame's parent joint's support)
        self.columns = joint_columns(model)[[model.frames[f].parentJoint for f in ids]]
        self.offsets = np.array([p[1] for p in points], dtype=float)  # (P, 3) [m] in the frame
        self.radii = np.array([p[2] for p in points])
        self.use_panel = np.array([p[3] for p in points])
        self.margins = np.array([margin if p[4] else 0.0 for p in points])
        self.door_angles: tuple[float, ...] = ()
        self._fixed: dict[int, tuple[np.ndarray, ...]] = {}  # _make_segments' by panel count
        self.door_rate = 0.0  # [rad/s] the panel's rate (set_motion)
        self.base_velocity = np.zeros(3)  # [m/s, m/s, rad/s] world-frame base rate (set_motion)
        self._cache_key: tuple[int, tuple[float, ...]] | None = None
        self._cache: tuple[np.ndarray, ...] = (np.zeros(0),) * 4  # _closest's four arrays
        self.set_door_angle(scene.door.closed_angle)

    def set_door_angle(self, *angles: float) -> None:
        """The panel's angles [rad] the arm is kept off (one or more)."""
        angles = tuple(float(a) for a in angles)
        if angles == self.door_angles:
            return
        self.door_angles = angles
        self._Barrier__q_cache = None  # the panel moved: recompute even if q did not change
        self._segments = self._make_segments()

    def set_motion(self, door_rate: float, base_velocity: Sequence[float]) -> None:
        """The panel's rate [rad/s] and the base's world-frame (xdot, ydot, thetadot) [m/s,
        m/s, rad/s] during the coming step: motion the IK does not command but must give way
        to."""
        self.door_rate = float(door_rate)
        self.base_velocity = np.asarray(base_velocity, dtype=float)

    def _make_segments(self) -> tuple[np.ndarray, ...]:
        """The walls' and the panels' mid-lines as segments, the walls first: starts (S, 2)
        [m], start-to-end (S, 2) [m], their inverse squared lengths (S,) [1/m^2], unit normals
        (S, 2), the half-thickness that is flat (S,) [m] and the half-thickness that is round
        (S,) [m].

        A wall is a box (the world's), flat at the jambs: a point's offset from the nearest
        point of the box, not of a capsule round its mid-line, which would stand half a wall's
        thickness into the doorway at each jamb. The panel is a capsule round its mid-plane,
        from the hinge, at each of the ``door_angles``."""
        n_walls, n_panels = len(self._wall_start), len(self.door_angles)
        if n_panels not in self._fixed:  # what does not turn with the panel, once per count
            wall_length2 = np.einsum("sk,sk->s", self._wall_dir, self._wall_dir)
            start = np.concatenate([self._wall_start, np.tile(self.hinge, (n_panels, 1))])
            inv_length2 = np.r_[1.0 / wall_length2, np.full(n_panels, self.width**-2)]
            across = np.empty((n_walls + n_panels, 2))
            across[:n_walls, 0], across[:n_walls, 1] = -self._wall_dir[:, 1], self._wall_dir[:, 0]
            across[:n_walls] /= np.sqrt(wall_length2)[:, None]
            along = np.concatenate([self._wall_dir, np.zeros((n_panels, 2))])
            flat = np.r_[np.full(n_walls, self.half_thickness), np.zeros(n_panels)]
            round_ = np.r_[np.zeros(n_walls), np.full(n_panels, self.panel_half_thickness)]
            self._fixed[n_panels] = (start, along, inv_length2, across, flat, round_)
        start, along, inv_length2, across, flat, round_ = self._fixed[n_panels]
        along, across = along.copy(), across.copy()
        cos = np.cos(self.door_angles)
        sin = np.sin(self.door_angles)
        along[n_walls:, 0], along[n_walls:, 1] = self.width * cos, self.width * sin
        across[n_walls:, 0], across[n_walls:, 1] = -sin, cos
        return start, along, inv_length2, across, flat, round_

    def _to_segments(self, p: np.ndarray) -> tuple[np.ndarray, ...]:
        """Planar distances (P, S) [m] of points ``p`` (P, 2) to the :meth:`_make_segments`,
        the x and y of the offsets from the nearest point of each (P, S) [m], where along
        each the nearest mid-line point lies (P, S) [-, 0 at the start, 1 at the end], and
        which points are inside a box or on a mid-line (P, S)."""
        start, along, inv_length2, across, flat, round_ = self._segments
        wx = p[:, 0:1] - start[:, 0]  # (P, S), x and y apart: fewer, faster array operations
        wy = p[:, 1:2] - start[:, 1]
        s = np.clip((wx * along[:, 0] + wy * along[:, 1]) * inv_length2, 0.0, 1.0)
        rx, ry = wx - s * along[:, 0], wy - s * along[:, 1]
        lateral = rx * across[:, 0] + ry * across[:, 1]
        flat_part = np.clip(lateral, -flat, flat)
        rx -= flat_part * across[:, 0]
        ry -= flat_part * across[:, 1]
        dist = np.sqrt(rx * rx + ry * ry)
        # a point inside a box or on a mid-line (rare): out through the nearer long face, at
        # minus its depth, so that the barrier still pushes it out
        sunk = dist < 1e-9
        if sunk.any():
            dist = np.where(sunk, np.abs(lateral) - flat, dist)
            side = np.where(lateral >= 0.0, 1.0, -1.0)
            rx = np.where(sunk, side * across[:, 0], rx)
            ry = np.where(sunk, side * across[:, 1], ry)
        return dist - round_, rx, ry, s, sunk

    def _closest(self, configuration) -> tuple[np.ndarray, ...]:
        """Barrier values (P,) [m], unit planar directions away from the segments (P, 2), the
        points (P, 3) [m], and the planar velocity of each one's closest segment point per
        unit panel rate (P, 2) [m/rad] (zero on the walls)."""
        key = (id(configuration.q), self.door_angles)
        if self._cache_key == key:
            return self._cache
        data = configuration.data
        frames = np.array([data.oMf[f].homogeneous for f in self.frames])[self.frame_of]
        pts = frames[:, :3, 3] + np.einsum("pij,pj->pi", frames[:, :3, :3], self.offsets)
        dist, rx, ry, s, sunk = self._to_segments(pts[:, :2])
        n_walls = len(self._wall_start)
        dist[:, n_walls:][~self.use_panel] = np.inf
        j = np.argmin(dist, axis=1)  # the walls first: a tie goes to the wall
        rows = np.arange(len(pts))
        h = dist[rows, j] - self.radii - self.margins
        n = np.stack([rx[rows, j], ry[rows, j]], axis=1)
        n /= np.where(sunk[rows, j], 1.0, np.maximum(np.hypot(n[:, 0], n[:, 1]), 1e-9))[:, None]
        # the closest point of a panel turns about the hinge: its planar velocity per rad/s
        along = self._segments[1][j] * (s[rows, j] * (j >= n_walls))[:, None]
        v_seg = np.stack([-along[:, 1], along[:, 0]], axis=1)
        self._cache_key, self._cache = key, (h, n, pts, v_seg)
        return self._cache

    def compute_barrier(self, configuration) -> np.ndarray:
        return self._closest(configuration)[0]

    def compute_qp_inequalities(
        self, configuration, dt: float = 1e-3
    ) -> tuple[np.ndarray, np.ndarray]:
        """``-J dq/dt <= gain h + dh/dt|panel, base``: the panel's closest point moving at
        ``door_rate`` takes from each row's rate, the base's motion (its own Jacobian columns
        times ``base_velocity``) adds to it; not on rows the arm's joints cannot change."""
        J = self.compute_jacobian(configuration)
        h, n, _, v_seg = self._closest(configuration)
        moving = -self.door_rate * np.einsum("pk,pk->p", n, v_seg) + J[:, :3] @ self.base_velocity
        reachable = np.linalg.norm(J[:, 3:], axis=1) > 1e-9
        return -J / dt, self.gain * h + np.where(reachable, moving, 0.0)

    def compute_jacobian(self, configuration) -> np.ndarray:
        """Row j: the rate of h_j per joint velocity, n_j . (velocity of point j) in the plane
        (:func:`point_rows`), n_j the unit direction away from the nearest segment."""
        _, n, pts, _ = self._closest(configuration)
        normals = np.zeros((len(n), 3))
        normals[:, :2] = n
        return point_rows(configuration.data, pts, normals, self.columns)


@dataclass
class IKStep:
    """Outcome of one IK step."""

    q_arm: np.ndarray  # [rad] integrated arm joint targets (6,)
    ok: bool  # the QP was solved
    solve_time_s: float  # [s] wall time of the whole step (model update, QP, integration)


class ArmController:
    """Pink differential IK of the Husky + UR10, one :meth:`step` per control period."""

    def __init__(
        self,
        scene: Scene,
        dt: float,
        settings: ArmSettings | None = None,
        robot: Manipulator = HUSKY_UR10,
        wall_half_thickness: float = 0.05,
        panel_half_thickness: float = 0.02,
        q_arm: Sequence[float] = READY,
    ) -> None:
        self.settings = s = settings or ArmSettings()
        self.dt = dt
        self.model, self.geom = pinocchio_models(robot)
        self.geom_data = pin.GeometryData(self.geom)
        q = np.zeros(self.model.nq)
        q[:3] = (scene.start.x, scene.start.y, scene.start.heading)
        q[3:] = q_arm
        self.q = q
        self.configuration = pink.Configuration(
            self.model,
            self.model.createData(),
            q,
            collision_model=self.geom,
            collision_data=self.geom_data,
        )
        self.ee_task = FrameTask(
            GRIP_FRAME,
            position_cost=s.position_cost,
            # grip frame axes: x vertical (down), y along the panel, z the approach
            orientation_cost=[s.yaw_cost, s.orientation_cost, s.orientation_cost],
        )
        self.ee_task.gain = s.task_gain
        self.posture_task = PostureTask(cost=s.posture_cost)
        self.posture_task.gain = s.task_gain
        self.set_posture(np.asarray(q_arm, dtype=float))
        # The base is driven by the base tracker, not by the IK: the QP has no base columns
        # (_solve), and its joints a (near) zero velocity limit for anyone using Pink's own.
        self.model.velocityLimit[:3] = 1e-9
        lift = self.model.joints[self.model.getJointId("shoulder_lift")].idx_q
        lo, hi = s.shoulder_lift_range
        self.model.lowerPositionLimit[lift] = max(self.model.lowerPositionLimit[lift], lo)
        self.model.upperPositionLimit[lift] = min(self.model.upperPositionLimit[lift], hi)
        self._limit_gain = ConfigurationLimit(self.model).config_limit_gain  # [-] Pink's
        self.self_collision = ArmSelfCollisionBarrier(
            n_collision_pairs=min(s.self_collision_pairs, len(self.geom.collisionPairs)),
            gain=s.barrier_gain,
            safe_displacement_gain=0.0,
            d_min=s.self_collision_distance,
        )
        self.walls = WallBarrier(
            scene,
            self.model,
            robot,
            s.wall_distance,
            s.barrier_gain,
            wall_half_thickness,
            panel_half_thickness,
        )
        self.barriers: list[Barrier] = [self.self_collision, self.walls]
        self.reaching = False
        self.target_position: np.ndarray | None = None
        self.robot = robot
        self.handle_height = scene.door.handle_height
        self.posture_costs = np.full(self.model.nv, s.posture_cost)
        self.posture_costs[3:6] = s.branch_cost

    # ---- targets ---------------------------------------------------------------------------
    def set_posture(self, q_arm: np.ndarray) -> None:
        """Hold the arm at joints ``q_arm`` [rad]; the shoulder pan's target is taken at the
        turn nearest the present pan (within its limits), so that stowing never swings the arm
        the long way round."""
        q = self.q.copy()
        q[3:] = q_arm
        pan = unwrap_near(q[3], self.q[3])
        if self.model.lowerPositionLimit[3] <= pan <= self.model.upperPositionLimit[3]:
            q[3] = pan
        self.posture_task.set_target(q)

    def set_ee_target(
        self, position: np.ndarray | None, rotation: np.ndarray | None = None
    ) -> None:
        """Aim the grip point at ``position`` (world) with ``rotation``; None: stow the arm."""
        if position is None:
            self.reaching = False
            self.target_position = None
            self.posture_task.cost = self.settings.stow_cost
            return
        self.reaching = True
        self.target_position = np.asarray(position, dtype=float).copy()
        self.posture_task.cost = self.posture_costs
        R = np.eye(3) if rotation is None else rotation
        self.ee_task.set_target(pin.SE3(R, np.asarray(position, dtype=float)))

    def sync(self, q_arm: Sequence[float]) -> None:
        """Restart the integration from measured joint angles (on releasing the handle, so
        that the servos do not spring back by what the grasp held them off their targets)."""
        self.q[3:] = q_arm

    def grip_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World pose of the grip point in the IK's configuration."""
        T = self.configuration.get_transform_frame_to_world(GRIP_FRAME)
        return T.translation.copy(), T.rotation.copy()

    def _branch_cost(self) -> float:
        """Weight of the reach posture on pan, lift and elbow: ``branch_cost`` while the grip
        point is far from its target, ``posture_cost`` at it [cost/rad]."""
        s = self.settings
        T = self.configuration.get_transform_frame_to_world(GRIP_FRAME)
        gap = float(np.linalg.norm(T.translation - self.target_position))
        near, far = s.branch_fade
        f = float(np.clip((gap - near) / (far - near), 0.0, 1.0))
        return s.posture_cost + f * (s.branch_cost - s.posture_cost)

    def _reach_posture(self, q: np.ndarray) -> np.ndarray:
        """The arm's reach-band posture (:func:`doorway.robots.reach_posture`) for the current
        target seen from the arm mount (the shoulder's axis) of configuration ``q``, which the
        IK's configuration holds; its pan turned to the nearest turn of the present one."""
        mount = self.configuration.get_transform_frame_to_world("shoulder_link").translation
        dx, dy = self.target_position[:2] - mount[:2]
        bearing = math.atan2(dy, dx) - q[2]
        ref = reach_posture(self.robot, self.handle_height, math.hypot(dx, dy), bearing)
        ref[0] = unwrap_near(ref[0], q[3])
        return ref

    def _solve(self, tasks: list) -> np.ndarray:
        """The arm's joint velocities [rad/s] (6,) of the step's QP; NaN if it has no solution.

        The QP is Pink's (:func:`pink.build_ik`: its tasks' objectives, the barriers'
        inequalities, the configuration and velocity limits) with the base's velocity fixed at
        zero, which is what the base's (near) zero velocity limit made of the full one: so over
        the arm's joints only, its limits as the box bounds the QP solver keeps apart from the
        barriers' rows. The base task (target: where the base is) drops out with the base's
        columns, and the barriers' objective terms are zero (``_NoSafeDisplacement``)."""
        c, dt = self.configuration, self.dt
        H = np.diag(np.full(6, self.settings.damping))
        f = np.zeros(6)
        for task in tasks:
            H_task, c_task = task.compute_qp_objective(c)
            H += H_task[3:, 3:]
            f += c_task[3:]
        rows = [barrier.compute_qp_inequalities(c, dt) for barrier in self.barriers]
        G = np.vstack([g[:, 3:] for g, _ in rows]) if rows else None
        h = np.concatenate([b for _, b in rows]) if rows else None
        # ConfigurationLimit (the gain of Pink's) and VelocityLimit, the arm's joints revolute
        q = c.q[3:]
        step = self.model.velocityLimit[3:] * dt
        lb = np.maximum(self._limit_gain * (self.model.lowerPositionLimit[3:] - q), -step)
        ub = np.minimum(self._limit_gain * (self.model.upperPositionLimit[3:] - q), step)
        try:
            dq = qpsolvers.solve_qp(H, f, G, h, lb=lb, ub=ub, solver=self.settings.solver)
        except (PinkError, QPError, ValueError):
            dq = None
        return np.full(6, np.nan) if dq is None else dq / dt

    # ---- one step --------------------------------------------------------------------------
    def step(
        self,
        base_pose: Sequence[float],
        door_angle: float,
        gripper_off_panel: bool = False,
        measured_door: float | None = None,
        door_rate: float = 0.0,
        base_velocity: Sequence[float] = (0.0, 0.0, 0.0),
        held: bool = False,
    ) -> IKStep:
        """Solve one IK step from the measured base pose and door angle; integrate the arm.

        ``door_angle`` [rad] is where the barriers see the panel (the door's target while the
        arm moves it); ``measured_door`` [rad], if given, is where it is: the arm is kept off
        both. ``gripper_off_panel`` keeps the wrist and gripper off the door panel too
        (normally they may come close: they hold its handle). ``door_rate`` [rad/s] and
        ``base_velocity`` (world xdot, ydot, thetadot [m/s, m/s, rad/s]) are the panel's and the
        base's motion, which the barriers give way to (:meth:`WallBarrier.set_motion`).
        ``held``: the hand holds or pushes the door, the barriers use
        ``ArmSettings.held_barrier_gain``.
        """
        t0 = time.perf_counter()
        gain = self.settings.held_barrier_gain if held else self.settings.barrier_gain
        for barrier in self.barriers:
            if barrier.gain[0] != gain:
                barrier.gain = np.full(barrier.dim, gain)
        q = self.q.copy()
        q[:3] = base_pose
        self.configuration.update(q)
        posture_target = self.posture_task.target_q
        if posture_target is not None:
            posture_target = posture_target.copy()
            posture_target[:3] = q[:3]
            if self.reaching:
                posture_target[3:] = self._reach_posture(q)
                self.posture_costs[3:6] = self._branch_cost()
            self.posture_task.set_target(posture_target)
        if measured_door is None or measured_door == door_angle:
            self.walls.set_door_angle(door_angle)
        else:
            self.walls.set_door_angle(door_angle, measured_door)
        self.walls.use_panel[-self.walls.n_hand :] = gripper_off_panel
        self.walls.set_motion(door_rate, base_velocity)
        tasks = [self.posture_task, self.ee_task] if self.reaching else [self.posture_task]
        v = np.zeros(self.model.nv)
        v[3:] = self._solve(tasks)
        ok = bool(np.all(np.isfinite(v)))
        if not ok:
            v[:] = 0.0
        self.q = pin.integrate(self.model, q, v * self.dt)
        lo = self.model.lowerPositionLimit[3:]
        hi = self.model.upperPositionLimit[3:]
        self.q[3:] = np.clip(self.q[3:], lo, hi)
        return IKStep(self.q[3:].copy(), ok, time.perf_counter() - t0)
