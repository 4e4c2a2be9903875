"""World: the MuJoCo model of a scene (floor, walls, door on its hinge, obstacles) with the robot.

Built from the same :class:`~doorway.scene.Scene` the planner reads, so the physics sees exactly
the planned geometry: the two wall segments as boxes, the door panel as a box on a hinge joint
(damping, dry friction, optional closer spring), a handle bar on each face that has one
(``[door] handles``), a frame around the doorway, and each disc obstacle as a cylinder.
The robot comes from :mod:`doorway.manipulator`.

Contact bits: environment geoms (class ``env``) collide only with robot geoms (classes ``robot``
and ``gripper``); robot geoms do not collide with each other (the IK keeps the arm off the base)
and environment geoms not with each other. The gripper never collides with the handle: the
grasp is the ``grasp`` equality (a ``connect`` between the grip site and the grasp site of the
start-side bar; ``grasp_back`` for the bar on the other face), switched on with
``data.eq_active`` by the simulation when they are close.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .exceptions import DoorwayError
from .manipulator import (
    ARM_JOINTS,
    GRIP_FRAME,
    HUSKY_UR10,
    Manipulator,
    robot_actuators_mjcf,
    robot_assets_mjcf,
)
from .manipulator import robot_mjcf as _robot_mjcf
from .scene import Door, Scene


def scene_manipulator(scene: Scene) -> Manipulator:
    """The robot ``doorway simulate`` builds for ``scene``: the scene's base outline (its
    ``[robot]`` disc or footprint) with the UR10 at its ``arm_mount``.

    A preset's own model is the starting point (its Husky box stays the collision shape when the
    footprint is the preset's); any other robot gets the Husky's mass, drive and top-plate
    height with the scene's outline.
    """
    from .robots import PRESETS

    robot = scene.robot
    base = PRESETS[robot.preset].manipulator if robot.preset in PRESETS else HUSKY_UR10
    mount = (float(robot.arm_mount[0]), float(robot.arm_mount[1]))
    shape = robot.shape
    if not shape.is_disc and base.footprint is None:
        husky = base.box_outline.vertices
        if {(round(x, 9), round(y, 9)) for x, y in shape.vertices} == {
            (round(x, 9), round(y, 9)) for x, y in husky
        }:
            return replace(base, mount_xy=mount)  # the preset's own box
    return replace(base, mount_xy=mount, footprint=shape)


@dataclass(frozen=True)
class WorldSettings:
    """Physical properties of the simulated world that the scene file does not hold."""

    timestep: float = 0.002  # [s] MuJoCo integration step
    wall_height: float = 2.2  # [m]
    door_height: float = 2.0  # [m] panel height
    obstacle_height: float = 1.0  # [m]
    # the handle's height and its grip axis off the panel are the scene's [door] handle_height
    # and handle_offset, the panel's mass, hinge damping, friction and closer its [door] mass,
    # damping, friction and closer_stiffness; the base's outline and the arm's mount its [robot]
    # (scene_manipulator)


class World:
    """A compiled MuJoCo model and data for one scene, with named accessors.

    Angles of the door are absolute world-frame panel angles like the planner's ``theta_door``.
    """

    def __init__(
        self,
        scene: Scene,
        settings: WorldSettings | None = None,
        robot: Manipulator | None = None,
        physics: Scene | None = None,
    ) -> None:
        import mujoco

        self.scene = scene
        # the scene MuJoCo simulates (doorway.faults: a door elsewhere than ``scene`` says);
        # every accessor below that computes from geometry (handle_pose, face_distance, the
        # door's absolute angle) uses ``scene``, as a robot knows only what it was told
        self.physics = physics or scene
        # [m] where the robot has seen each bar (face +1, -1) off where the scene puts it: along
        # the panel, out of it (kept 0), up (sense_handle; zero until the bar was looked at)
        self.handle_shift = {1: np.zeros(3), -1: np.zeros(3)}
        self.settings = settings or WorldSettings()
        self.robot = robot = robot or scene_manipulator(scene)
        self.xml = world_mjcf(self.physics, self.settings, robot)
        try:
            self.model = mujoco.MjModel.from_xml_string(self.xml)
        except ValueError as exc:  # a MuJoCo compile error is a bug of ours, say so
            raise DoorwayError(
                f"the MuJoCo model of scene {scene.name!r} did not compile: {exc}"
            ) from exc
        self.data = mujoco.MjData(self.model)
        m = self.model
        jid = {n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in _joint_names()}
        self.base_qpos = np.array([m.jnt_qposadr[jid[n]] for n in ("base_x", "base_y", "base_yaw")])
        self.base_dof = np.array([m.jnt_dofadr[jid[n]] for n in ("base_x", "base_y", "base_yaw")])
        self.arm_qpos = np.array([m.jnt_qposadr[jid[n]] for n in ARM_JOINTS])
        self.arm_dof = np.array([m.jnt_dofadr[jid[n]] for n in ARM_JOINTS])
        self.door_qpos = int(m.jnt_qposadr[jid["door_hinge"]])
        self.door_dof = int(m.jnt_dofadr[jid["door_hinge"]])

        def aid(name: str) -> int:
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name)

        self.drive_act = np.array([aid(n) for n in ("drive_forward", "drive_lateral", "drive_yaw")])
        self.arm_act = np.array([aid(n) for n in ARM_JOINTS])
        self.grip_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, GRIP_FRAME)
        # face +1: the bar on the start side's face; -1: the bar on the other face
        self.handle_sites = {
            f: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, n)
            for f, n in ((1, "handle_grasp"), (-1, "handle_grasp_back"))
        }
        self.grasp_eqs = {
            f: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, n)
            for f, n in ((1, "grasp"), (-1, "grasp_back"))
        }
        self.gripper_geoms = frozenset(
            i for i in range(m.ngeom) if m.geom_bodyid[i] == m.body("gripper").id
        )
        self.handle_geoms = frozenset(
            i for i in range(m.ngeom) if m.geom_bodyid[i] == m.body("door_handle").id
        )
        self.panel_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "door_panel")

    # ---- state ---------------------------------------------------------------------------
    def set_base_pose(self, x: float, y: float, theta: float) -> None:
        self.data.qpos[self.base_qpos] = (x, y, theta)

    def base_pose(self) -> np.ndarray:
        """(x, y, theta) of the base centre [m, m, rad]."""
        return self.data.qpos[self.base_qpos].copy()

    def base_velocity(self) -> np.ndarray:
        """World-frame (xdot, ydot, thetadot) [m/s, m/s, rad/s]."""
        return self.data.qvel[self.base_dof].copy()

    def door_angle(self) -> float:
        """Absolute panel angle, as the planner's theta_door [rad]."""
        return self.scene.door.closed_angle + float(self.data.qpos[self.door_qpos])

    def door_rate(self) -> float:
        """Panel angular velocity [rad/s]."""
        return float(self.data.qvel[self.door_dof])

    def arm_q(self) -> np.ndarray:
        return self.data.qpos[self.arm_qpos].copy()

    def set_arm_q(self, q: np.ndarray) -> None:
        self.data.qpos[self.arm_qpos] = q
        self.data.ctrl[self.arm_act] = q

    def grip_position(self) -> np.ndarray:
        return self.data.site_xpos[self.grip_site].copy()

    def handle_position(self, face: int = 1) -> np.ndarray:
        return self.data.site_xpos[self.handle_sites[face]].copy()

    @property
    def grasped(self) -> bool:
        return any(bool(self.data.eq_active[e]) for e in self.grasp_eqs.values())

    def set_grasp(self, active: bool, face: int = 1) -> None:
        """Close (``active``) or open the grasp of bar ``face``; opening releases both bars."""
        if active:
            self.data.eq_active[self.grasp_eqs[face]] = 1
        else:
            for e in self.grasp_eqs.values():
                self.data.eq_active[e] = 0

    def grasp_wrench(self) -> np.ndarray:
        """[N] the force the handle puts on the hand through the active grasp, in the world frame
        (zeros when nothing is grasped, or before the closed grasp's first physics step). A
        ``connect`` equality's three rows are the world-frame force on its first site, the grip
        point; it stands in for a wrist force/torque sensor."""
        import mujoco

        d = self.data
        active = [e for e in self.grasp_eqs.values() if d.eq_active[e]]
        if not active or d.nefc == 0:
            return np.zeros(3)
        rows = np.flatnonzero(
            (d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
            & np.isin(d.efc_id[: d.nefc], active)
        )
        if len(rows) != 3:
            return np.zeros(3)
        return np.array(d.efc_force[rows], dtype=float)

    def grasp_force(self) -> float:
        """[N] the magnitude of :meth:`grasp_wrench`."""
        return float(np.linalg.norm(self.grasp_wrench()))

    def face_distance(self, door_angle: float, xy: np.ndarray) -> float:
        """Signed distance of ``xy`` from the panel's mid-plane, positive on the start-side
        face (the face of bar +1) [m]."""
        side = float(self.scene.start_side)
        c, sn = math.cos(door_angle), math.sin(door_angle)
        n = side * np.array([-sn, c])
        return float(n @ (np.asarray(xy[:2], dtype=float) - np.asarray(self.scene.door.hinge)))

    def handle_pose(
        self, door_angle: float, approach: float = 0.0, face: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation of a grasp of the handle with the panel at ``door_angle``.

        ``face`` +1 is the bar on the start side's face, -1 the bar on the other face. The grasp
        frame's z axis (the gripper's approach) points into that face when ``approach`` is 0; a
        positive ``approach`` [rad] turns it about the vertical bar towards the hinge (the
        gripper then comes from the free edge's side), a negative one towards the free edge. Its
        x axis points down, so the fingers straddle the vertical bar.
        Computed from the scene geometry, not from the simulator, so the IK can aim at the
        handle of any (measured or planned) door angle.
        """
        door, shift = self.scene.door, self.handle_shift[face]
        p, R = self._face_pose(
            door_angle, face, door.handle_distance + shift[0], door.handle_offset + shift[1],
            approach,
        )  # fmt: skip
        p[2] += shift[2]
        return p, R

    def sense_handle(
        self,
        face: int,
        door_angle: float,
        sigma: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> float:
        """Look at bar ``face`` (a wrist camera's handle detection close up): its position in
        the simulator plus Gaussian noise ``sigma`` [m] per axis. From it, keeping the hinge
        where the scene puts it and the bar ``handle_offset`` off the panel: the bar's distance
        from the hinge and its height, kept for every later :meth:`handle_pose`
        (:attr:`handle_shift`), and the correction [rad] to add to the measured ``door_angle``
        (the panel's angle that puts the bar where it was seen), returned."""
        seen = self.handle_position(face)
        if sigma > 0.0:
            seen = seen + (rng or np.random.default_rng()).normal(0.0, sigma, 3)
        door = self.scene.door
        rel = seen[:2] - np.asarray(door.hinge, dtype=float)
        offset = face * float(self.scene.start_side) * door.handle_offset  # along the normal
        along = math.sqrt(max(float(rel @ rel) - offset * offset, 1e-6))
        angle = math.atan2(rel[1], rel[0]) - math.atan2(offset, along)
        self.handle_shift[face] = np.array(
            [along - door.handle_distance, 0.0, seen[2] - door.handle_height]
        )
        return (angle - door_angle + math.pi) % (2.0 * math.pi) - math.pi

    def push_pose(
        self, door_angle: float, face: int, distance: float, depth: float = 0.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation of the grip point pushing face ``face`` (as in
        :meth:`handle_pose`) ``distance`` [m] from the hinge at the handle's height: on the
        face's surface, ``depth`` [m] into the panel (the press), the approach into the face."""
        offset = 0.5 * self.scene.door.thickness - depth
        return self._face_pose(door_angle, face, distance, offset)

    def _face_pose(
        self, door_angle: float, face: int, distance: float, offset: float, approach: float = 0.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """The grip frame ``distance`` [m] along the panel from the hinge and ``offset`` [m] out
        of its mid-plane on face ``face``, at the handle's height, turned ``approach`` [rad]
        about the vertical (see :meth:`handle_pose`)."""
        door = self.scene.door
        side = float(self.scene.start_side)
        c, sn = math.cos(door_angle), math.sin(door_angle)
        along = np.array([c, sn, 0.0])
        normal = np.array([-sn, c, 0.0])  # the panel's +y (the wall normal when closed)
        hinge = np.array([*door.hinge, 0.0])
        out = face * side * normal  # the face's outward normal
        p = hinge + distance * along + offset * out
        p[2] = door.handle_height
        z = -math.cos(approach) * out - math.sin(approach) * along
        x = np.array([0.0, 0.0, -1.0])
        R = np.column_stack([x, np.cross(z, x), z])
        return p, R

    def approach_angle(
        self, door_angle: float, base_xy: np.ndarray, limit: float, face: int = 1
    ) -> float:
        """The ``approach`` of :meth:`handle_pose` that looks from ``base_xy`` at bar ``face``.

        Clipped to [-limit, limit] [rad]: a base level with the panel's plane (as pull plans
        put it once the door is half open) gets a grasp from the free edge's side.
        """
        p, _ = self.handle_pose(door_angle, 0.0, face)
        side = float(self.scene.start_side)
        c, sn = math.cos(door_angle), math.sin(door_angle)
        into = -face * side * np.array([-sn, c])
        to_hinge = -np.array([c, sn])
        v = p[:2] - np.asarray(base_xy[:2], dtype=float)
        return float(np.clip(math.atan2(v @ to_hinge, v @ into), -limit, limit))


def _joint_names() -> tuple[str, ...]:
    return ("base_x", "base_y", "base_yaw", *ARM_JOINTS, "door_hinge")


def _f(v: float) -> str:
    return repr(float(v))


def _v(*v: float) -> str:
    return " ".join(_f(x) for x in v)


def _yaw_quat(a: float) -> str:
    return _v(math.cos(a / 2), 0.0, 0.0, math.sin(a / 2))


def _segment_box(
    name: str, a: tuple[float, float], b: tuple[float, float], thickness: float, s: WorldSettings
) -> str:
    (ax, ay), (bx, by) = a, b
    length = math.hypot(bx - ax, by - ay)
    yaw = math.atan2(by - ay, bx - ax)
    pos = _v((ax + bx) / 2, (ay + by) / 2, s.wall_height / 2)
    size = _v(length / 2, thickness / 2, s.wall_height / 2)
    return (
        f'<geom name="{name}" class="env" type="box" pos="{pos}" quat="{_yaw_quat(yaw)}" '
        f'size="{size}" rgba="0.82 0.8 0.76 1"/>'
    )


def door_inertia(mass: float, width: float, height: float, thickness: float) -> tuple[float, ...]:
    """Principal moments of a solid slab about its centre [kg m^2]: x along the width, y through
    the thickness, z up (each pair sums to more than the third, as MuJoCo requires)."""
    m, w, h, t = mass, width, height, thickness
    return (m * (t * t + h * h) / 12, m * (w * w + h * h) / 12, m * (w * w + t * t) / 12)


def _handle_bars(door: Door, side: float, bar_half: float) -> list[str]:
    """The handle's bars (a bar on each face, or on the start-side face only: ``[door]
    handles``) and the stand-offs that join them to the panel, in the handle's body frame;
    ``side`` is the start-side face's sign across the panel."""
    hoff, rgba = door.handle_offset, 'rgba="0.8 0.8 0.85 1"'
    out = []
    for face in door.handle_faces:
        y = (side if face == "start_side" else -side) * hoff
        out.append(
            f'    <geom name="handle_bar_{face}" class="env" type="cylinder" '
            f'pos="{_v(0, y, 0)}" size="{_v(0.013, bar_half)}" {rgba}/>'
        )
        for z in (bar_half - 0.01, -bar_half + 0.01):  # the stand-off from the panel to the bar
            out.append(
                f'    <geom class="visual" type="box" size="{_v(0.01, hoff / 2, 0.01)}" '
                f'pos="{_v(0, y / 2, z)}" {rgba}/>'
            )
    return out


def world_mjcf(
    scene: Scene, settings: WorldSettings | None = None, robot: Manipulator | None = None
) -> str:
    """The MJCF text of ``scene`` with the robot at the origin (the simulation places it)."""
    s = settings or WorldSettings()
    robot = robot or scene_manipulator(scene)
    door = scene.door
    hx, hy = door.hinge
    swing_lo, swing_hi = min(0.0, door.swing), max(0.0, door.swing)
    pad = math.radians(2.0)
    side = float(scene.start_side)
    w = door.width
    panel_z = s.door_height / 2 + 0.01
    t = door.thickness
    bar_half = 0.06  # [m] half length of the handle bar
    grasp_quat = _rotation_quat(
        np.column_stack([(0.0, 0.0, -1.0), (side, 0.0, 0.0), (0.0, -side, 0.0)])
    )
    back_quat = _rotation_quat(
        np.column_stack([(0.0, 0.0, -1.0), (-side, 0.0, 0.0), (0.0, side, 0.0)])
    )
    center = np.array(door.hinge) + (w / 2) * np.array(door.direction(door.closed_angle))
    walls = "\n    ".join(
        _segment_box(f"wall_{i}", a, b, scene.wall_thickness, s)
        for i, (a, b) in enumerate(scene.wall_segments)
    )
    obstacles = "\n    ".join(
        f'<geom name="obstacle_{i}" class="env" type="cylinder" '
        f'pos="{_v(o.center[0], o.center[1], s.obstacle_height / 2)}" '
        f'size="{_v(o.radius, s.obstacle_height / 2)}" rgba="0.55 0.3 0.3 1"/>'
        for i, o in enumerate(scene.obstacles)
    )
    ex, ey = door.direction(door.closed_angle)
    header_z = s.door_height + (s.wall_height - s.door_height) / 2
    frame = (
        f'<geom name="door_header" class="env" type="box" '
        f'pos="{_v(center[0], center[1], header_z)}" quat="{_yaw_quat(door.closed_angle)}" '
        f'size="{_v(w / 2, scene.wall_thickness / 2, (s.wall_height - s.door_height) / 2)}" '
        'rgba="0.82 0.8 0.76 1"/>'
    )
    for i, (px, py) in enumerate(((hx, hy), (hx + w * ex, hy + w * ey))):
        frame += (
            f'\n    <geom name="jamb_{i}" class="visual" type="box" '
            f'pos="{_v(px, py, s.door_height / 2)}" quat="{_yaw_quat(door.closed_angle)}" '
            f'size="{_v(0.02, scene.wall_thickness / 2 + 0.01, s.door_height / 2)}" '
            'rgba="0.45 0.3 0.2 1"/>'
        )
    extent = max(8.0, 2.0 * (scene.wall_extent + w))
    closer = (
        f' stiffness="{_f(door.closer_stiffness)}" springref="0"'
        if door.closer_stiffness > 0
        else ""
    )
    m, hh = door.mass, s.door_height
    panel_inertia = _v(*door_inertia(m, w, hh, t))
    hoff = door.handle_offset
    handle_z = door.handle_height
    door_xml = "\n    ".join(
        [
            f'<body name="door" pos="{_v(hx, hy, 0.0)}" quat="{_yaw_quat(door.closed_angle)}">',
            f'  <joint name="door_hinge" type="hinge" axis="0 0 1" '
            f'range="{_v(swing_lo - pad, swing_hi + pad)}" damping="{_f(door.damping)}" '
            f'frictionloss="{_f(door.friction)}"{closer}/>',
            f'  <inertial pos="{_v(w / 2, 0, panel_z)}" mass="{_f(m)}" '
            f'diaginertia="{panel_inertia}"/>',
            f'  <geom name="door_panel" class="env" type="box" pos="{_v(w / 2, 0, panel_z)}" '
            f'size="{_v(w / 2 - 0.01, t / 2, hh / 2)}" rgba="0.62 0.44 0.27 1"/>',
            f'  <body name="door_handle" pos="{_v(door.handle_distance, 0, handle_z)}">',
            *_handle_bars(door, side, bar_half),
            f'    <site name="handle_grasp" pos="{_v(0, side * hoff, 0)}" quat="{grasp_quat}" '
            'size="0.015" rgba="0 1 0 1"/>',
            f'    <site name="handle_grasp_back" pos="{_v(0, -side * hoff, 0)}" '
            f'quat="{back_quat}" size="0.015" rgba="0 1 0 1"/>',
            "  </body>",
            "</body>",
        ]
    )
    robot_xml = _robot_mjcf(robot)
    light = _v(center[0], center[1], 6.0)
    light2 = _v(center[0] - 3, center[1] - 3, 4.0)
    return f"""<mujoco model="doorway-{scene.name}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{_f(s.timestep)}" integrator="implicitfast" cone="elliptic"/>
  <visual>
    <global offwidth="1280" offheight="720"/>
    <quality shadowsize="2048"/>
  </visual>
  <default>
    <default class="env"><geom contype="1" conaffinity="2" friction="0.8 0.01 0.001"/></default>
    <default class="robot"><geom contype="2" conaffinity="1"/></default>
    <default class="gripper"><geom contype="2" conaffinity="1"/></default>
    <default class="visual"><geom contype="0" conaffinity="0" group="2"/></default>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" width="512" height="512"
             rgb1="0.72 0.74 0.76" rgb2="0.66 0.68 0.7"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.9 0.92 0.95" rgb2="0.6 0.65 0.7"
             width="256" height="256"/>
    {robot_assets_mjcf(robot)}
  </asset>
  <worldbody>
    <light pos="{light}" dir="0 0 -1" directional="true" diffuse="0.6 0.6 0.6" castshadow="false"/>
    <light pos="{light2}" dir="0.5 0.5 -0.7" diffuse="0.3 0.3 0.3"/>
    <geom name="floor" class="env" type="plane" size="{_v(extent, extent, 0.1)}" material="floor"/>
    {walls}
    {frame}
    {obstacles}
    {door_xml}
    {robot_xml}
  </worldbody>
  <contact>
    <exclude body1="gripper" body2="door_handle"/>
  </contact>
  <equality>
    <connect name="grasp" site1="{GRIP_FRAME}" site2="handle_grasp" active="false"
             solref="0.01 1"/>
    <connect name="grasp_back" site1="{GRIP_FRAME}" site2="handle_grasp_back" active="false"
             solref="0.01 1"/>
  </equality>
  <actuator>
    {robot_actuators_mjcf(robot)}
  </actuator>
</mujoco>
"""


def _rotation_quat(R: np.ndarray) -> str:
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).reshape(9))
    return _v(*q)
