"""Arm controller: differential inverse kinematics with Pink on the whole mobile manipulator.

One quadratic program per control step (paper Sec. 3, eq. "Differential Inverse Kinematics"):

* a base task on ``base_link`` whose target is the measured base pose (the base is driven by the
  base tracker, not by the IK, so the IK keeps it where localisation puts it);
* an end-effector task on the grip point whose target the simulation sets (pre-grasp pose, the
  handle, or nothing when the arm is stowed);
* a posture task towards a reference arm posture (regularisation, and the stow target);
* joint position and velocity limits (UR10 numbers);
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
from pink.barriers import Barrier, SelfCollisionBarrier
from pink.exceptions import PinkError
from pink.limits import ConfigurationLimit, VelocityLimit
from pink.tasks import FrameTask, PostureTask
from qpsolvers.exceptions import QPError

from .kinematics import unwrap_near
from .manipulator import BASE_FRAME, GRIP_FRAME, HUSKY_UR10, READY, Manipulator, pinocchio_models
from .robots import reach_posture
from .scene import Scene

Point2 = tuple[float, float]


@dataclass(frozen=True)
class ArmSettings:
    """Weights and gains of the IK problem."""

    position_cost: float = 1.0  # [cost/m] end-effector position
    orientation_cost: float = 0.3  # [cost/rad] end-effector tilt and roll about the approach
    yaw_cost: float = 0.3  # [cost/rad] end-effector yaw about the vertical (approach angle)
    base_cost: float = 50.0  # [cost/m] base task (target: measured pose)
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

    The closest pairs are chosen once for the values and the rows alike, and a row is n .
    (v1 + w1 x r1) - n . (v2 + w2 x r2): the rate at which the pair's nearest points separate
    along their unit offset n, from each capsule's joint twist (LOCAL_WORLD_ALIGNED) and the
    lever arm r of its nearest point. Pink's own computes the same with more Python per pair
    (a third of the IK's time on the examples, 2026-12-24)."""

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
        """The Jacobian's rows of the collision pairs ``pairs``."""
        model, data = configuration.model, configuration.data
        geometry = configuration.collision_model
        results = configuration.collision_data.distanceResults
        frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        rows = np.zeros((self.dim, model.nv))
        for i, k in enumerate(pairs):
            pair, result = geometry.collisionPairs[int(k)], results[int(k)]
            near = (np.asarray(result.getNearestPoint1()), np.asarray(result.getNearestPoint2()))
            gap = near[0] - near[1]
            # touching (the points equal to 1e-8 m + 1e-5 of their size, as Pink's test):
            # no direction to separate along
            if all(abs(g) <= 1e-8 + 1e-5 * abs(b) for g, b in zip(gap, near[1], strict=True)):
                continue
            nx, ny, nz = gap / math.sqrt(float(gap @ gap))
            for geom, point, sign in ((pair.first, near[0], 1.0), (pair.second, near[1], -1.0)):
                joint = geometry.geometryObjects[geom].parentJoint
                lx, ly, lz = point - data.oMi[joint].translation  # the lever arm
                # (n, lever x n): the weights of the joint twist's linear and angular rows
                weights = np.array(
                    [nx, ny, nz, ly * nz - lz * ny, lz * nx - lx * nz, lx * ny - ly * nx]
                )
                rows[i] += sign * (weights @ pin.getJointJacobian(model, data, joint, frame))
        return np.nan_to_num(rows)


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
        self._wall_start = np.array([a for a, _ in scene.wall_segments], dtype=float)  # (W, 2)
        self._wall_dir = np.array([b for _, b in scene.wall_segments], dtype=float)
        self._wall_dir -= self._wall_start  # (W, 2) [m] start to end
        self._wall_length2 = np.einsum("sk,sk->s", self._wall_dir, self._wall_dir)
        self._wall_across = np.stack([-self._wall_dir[:, 1], self._wall_dir[:, 0]], axis=1)
        self._wall_across /= np.sqrt(self._wall_length2)[:, None]  # (W, 2) unit normals
        self.hinge = np.array(scene.door.hinge)
        self.width = scene.door.width
        self.half_thickness = half_thickness
        self.panel_half_thickness = panel_half_thickness
        ids = [model.getFrameId(p[0]) for p in points]
        self.frames = list(dict.fromkeys(ids))  # the distinct frames, in the points' order
        self.frame_of = np.array([self.frames.index(f) for f in ids])  # (P,) into self.frames
        self.offsets = np.array([p[1] for p in points], dtype=float)  # (P, 3) [m] in the frame
        self.radii = np.array([p[2] for p in points])
        self.use_panel = np.array([p[3] for p in points])
        self.margins = np.array([margin if p[4] else 0.0 for p in points])
        self.door_angles: tuple[float, ...] = (scene.door.closed_angle,)
        self.door_rate = 0.0  # [rad/s] the panel's rate (set_motion)
        self.base_velocity = np.zeros(3)  # [m/s, m/s, rad/s] world-frame base rate (set_motion)
        self._cache_key: tuple[int, tuple[float, ...]] | None = None
        self._cache: tuple[np.ndarray, ...] = (np.zeros(0),) * 5  # _closest's five arrays

    def set_door_angle(self, *angles: float) -> None:
        """The panel's angles [rad] the arm is kept off (one or more)."""
        self.door_angles = tuple(float(a) for a in angles)
        self._Barrier__q_cache = None  # the panel moved: recompute even if q did not change

    def set_motion(self, door_rate: float, base_velocity: Sequence[float]) -> None:
        """The panel's rate [rad/s] and the base's world-frame (xdot, ydot, thetadot) [m/s,
        m/s, rad/s] during the coming step: motion the IK does not command but must give way
        to."""
        self.door_rate = float(door_rate)
        self.base_velocity = np.asarray(base_velocity, dtype=float)

    def _to_walls(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Planar distances (P, W) [m] of points ``p`` (P, 2) to the walls' boxes and unit
        directions away from them (P, W, 2).

        The walls are boxes (the world's), flat at the jambs: the point's offset from the
        nearest point of the box, not of a capsule round its mid-line, which would stand half a
        wall's thickness into the doorway at each jamb."""
        a, d, across = self._wall_start, self._wall_dir, self._wall_across
        w = p[:, None] - a[None]  # (P, W, 2)
        s = np.clip(np.einsum("psk,sk->ps", w, d) / self._wall_length2, 0.0, 1.0)
        r = w - s[..., None] * d[None]
        lateral = np.einsum("psk,sk->ps", r, across)
        r -= np.clip(lateral, -self.half_thickness, self.half_thickness)[..., None] * across
        dist = np.linalg.norm(r, axis=-1)
        unit = r / np.maximum(dist, 1e-9)[..., None]
        # a point inside a wall's box (rare): out through the nearer long face, at minus its
        # depth, so that the barrier still pushes it out
        sunk = dist < 1e-9
        if sunk.any():
            side = np.where(lateral >= 0.0, 1.0, -1.0)[..., None] * across[None]
            unit = np.where(sunk[..., None], side, unit)
            dist = np.where(sunk, np.abs(lateral) - self.half_thickness, dist)
        return dist, unit

    def _to_panels(self, p: np.ndarray) -> tuple[np.ndarray, ...]:
        """Planar distances (P, K) [m] of points ``p`` (P, 2) to the panel's capsules at the
        ``door_angles``, unit directions away from them (P, K, 2), and each closest point's
        offset from the hinge (P, K, 2) [m]."""
        edges = self.width * np.array([[math.cos(a), math.sin(a)] for a in self.door_angles])
        w = p[:, None] - self.hinge  # (P, 1, 2)
        s = np.clip(np.einsum("pok,sk->ps", w, edges) / self.width**2, 0.0, 1.0)
        closest = s[..., None] * edges[None]  # (P, K, 2)
        r = w - closest
        dist = np.linalg.norm(r, axis=-1)
        unit = r / np.maximum(dist, 1e-9)[..., None]
        return dist - self.panel_half_thickness, unit, closest

    def _closest(self, configuration) -> tuple[np.ndarray, ...]:
        """Barrier values (P,) [m], unit planar directions away from the segments (P, 2), the
        points (P, 3) [m], the planar velocity of each one's closest segment point per unit
        panel rate (P, 2) [m/rad] (zero on the walls), and each point's lever arm from its
        frame's origin (P, 3) [m]."""
        key = (id(configuration.q), self.door_angles)
        if self._cache_key == key:
            return self._cache
        data = configuration.data
        placements = [data.oMf[f] for f in self.frames]
        origins = np.array([m.translation for m in placements])[self.frame_of]  # (P, 3)
        turns = np.array([m.rotation for m in placements])[self.frame_of]  # (P, 3, 3)
        pts = origins + np.einsum("pij,pj->pi", turns, self.offsets)
        to_wall, away_wall = self._to_walls(pts[:, :2])
        to_panel, away_panel, on_panel = self._to_panels(pts[:, :2])
        to_panel = np.where(self.use_panel[:, None], to_panel, np.inf)
        dist = np.concatenate([to_wall, to_panel], axis=1)  # (P, W + K), the panels last
        j = np.argmin(dist, axis=1)
        rows = np.arange(len(pts))
        h = dist[rows, j] - self.radii - self.margins
        n = np.concatenate([away_wall, away_panel], axis=1)[rows, j]
        # the closest point of a panel turns about the hinge: its planar velocity per rad/s
        n_walls = to_wall.shape[1]
        arm = on_panel[rows, np.maximum(j - n_walls, 0)]
        v_seg = np.where((j >= n_walls)[:, None], np.stack([-arm[:, 1], arm[:, 0]], axis=1), 0.0)
        self._cache_key, self._cache = key, (h, n, pts, v_seg, pts - origins)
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
        h, n, _, v_seg, _ = self._closest(configuration)
        moving = -self.door_rate * np.einsum("pk,pk->p", n, v_seg) + J[:, :3] @ self.base_velocity
        reachable = np.linalg.norm(J[:, 3:], axis=1) > 1e-9
        return -J / dt, self.gain * h + np.where(reachable, moving, 0.0)

    def compute_jacobian(self, configuration) -> np.ndarray:
        """Row j: the rate of h_j per joint velocity, n_j . (v + w x r_j) in the plane, with
        (v, w) the frame's LOCAL_WORLD_ALIGNED twist per joint velocity, r_j the point's lever
        arm from the frame's origin and n_j the unit direction away from the nearest segment."""
        model, data = configuration.model, configuration.data
        _, n, _, _, r = self._closest(configuration)
        frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        twists = np.array([pin.getFrameJacobian(model, data, f, frame) for f in self.frames])
        # n . (v + w x r), planar: the weights of the twist's six rows, one set per point
        nx, ny = n[:, 0], n[:, 1]
        zero = np.zeros_like(nx)
        weights = np.stack(
            [nx, ny, zero, -ny * r[:, 2], nx * r[:, 2], ny * r[:, 0] - nx * r[:, 1]], axis=1
        )
        return np.einsum("pk,pkv->pv", weights, twists[self.frame_of])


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
        self.base_task = FrameTask(
            BASE_FRAME, position_cost=s.base_cost, orientation_cost=s.base_cost
        )
        self.posture_task = PostureTask(cost=s.posture_cost)
        self.posture_task.gain = s.task_gain
        self.set_posture(np.asarray(q_arm, dtype=float))
        # The base is driven by the base tracker, not by the IK: its joints get a (near) zero
        # velocity limit so that neither the tasks nor the barriers can lean on base motion.
        self.model.velocityLimit[:3] = 1e-9
        lift = self.model.joints[self.model.getJointId("shoulder_lift")].idx_q
        lo, hi = s.shoulder_lift_range
        self.model.lowerPositionLimit[lift] = max(self.model.lowerPositionLimit[lift], lo)
        self.model.upperPositionLimit[lift] = min(self.model.upperPositionLimit[lift], hi)
        self.limits = [ConfigurationLimit(self.model), VelocityLimit(self.model)]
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
        self.base_task.set_target(self.configuration.get_transform_frame_to_world(BASE_FRAME))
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
        tasks = [self.base_task, self.posture_task]
        if self.reaching:
            tasks.append(self.ee_task)
        ok = True
        try:
            v = pink.solve_ik(
                self.configuration,
                tasks,
                self.dt,
                solver=self.settings.solver,
                damping=self.settings.damping,
                limits=self.limits,
                barriers=self.barriers,
                safety_break=False,
            )
        except (PinkError, QPError, ValueError):
            ok = False
            v = np.zeros(self.model.nv)
        if not np.all(np.isfinite(v)):
            ok, v = False, np.zeros(self.model.nv)
        v[:3] = 0.0  # the base follows the tracker; the IK only moves the arm
        self.q = pin.integrate(self.model, q, v * self.dt)
        lo = self.model.lowerPositionLimit[3:]
        hi = self.model.upperPositionLimit[3:]
        self.q[3:] = np.clip(self.q[3:], lo, hi)
        return IKStep(self.q[3:].copy(), ok, time.perf_counter() - t0)
