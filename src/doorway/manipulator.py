"""Manipulator: the Husky + UR10 mobile manipulator as one description, written as MJCF and URDF.

One Python description (the frozen dataclasses below) is the only source of the robot's numbers.
:func:`robot_mjcf` writes it as a MuJoCo body tree (for the physics) and :func:`robot_urdf` as a
URDF string (for Pinocchio and Pink); :func:`pinocchio_models` adds the collision capsules to the
Pinocchio model from the same description. ``tests/test_manipulator.py`` checks that MuJoCo and
Pinocchio agree on the forward kinematics.

Sources of the numbers (see docs/simulation.md):

* Base: Clearpath Robotics, "Husky Unmanned Ground Vehicle" spec sheet (A200): external
  dimensions 990 x 670 x 390 mm, mass 50 kg, max speed 1.0 m/s, ground clearance 130 mm,
  wheels 330 mm. The wheels here are drawn, not simulated.
* Arm: Universal Robots, "DH parameters for calculations of kinematics and dynamics" (UR10, CB3):
  d1 = 0.1273, a2 = -0.612, a3 = -0.5723, d4 = 0.163941, d5 = 0.1157, d6 = 0.0922 m;
  alpha = (pi/2, 0, 0, pi/2, -pi/2, 0); link masses 7.1, 12.7, 4.27, 2.0, 2.0, 0.365 kg and the
  centres of mass listed below in each link's DH frame. UR publish no inertia tensors there; the
  inertias here are those of solid cylinders around the collision capsules (an approximation).
  Joint limits from the UR10 user manual: +-360 deg everywhere, 120 deg/s on the base and
  shoulder joints, 180 deg/s on the others; torques 330, 330, 150, 56, 56, 56 N m.
* Gripper: a simple fixed two-finger shape (not a real product); 0.8 kg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .footprint import Footprint

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]  # (w, x, y, z)

ARM_JOINTS = (
    "shoulder_pan",
    "shoulder_lift",
    "elbow",
    "wrist_1",
    "wrist_2",
    "wrist_3",
)
BASE_JOINTS = ("base_x", "base_y", "base_yaw")
GRIP_FRAME = "grip"  # point between the fingertips; the grasp holds it on the handle
BASE_FRAME = "base_link"


@dataclass(frozen=True)
class Capsule:
    """A collision capsule in its link's frame."""

    start: Vec3  # [m] one end of the segment
    end: Vec3  # [m] the other end
    radius: float  # [m]


@dataclass(frozen=True)
class Box:
    center: Vec3  # [m] in the link frame
    half_size: Vec3  # [m]


@dataclass(frozen=True)
class Link:
    """A rigid link hanging from its parent by a revolute joint (or rigidly, ``joint=None``)."""

    name: str
    parent: str
    joint: str | None  # revolute joint about the link frame's z axis; None: fixed
    origin: Vec3  # [m] joint frame in the parent link frame, position
    rotation_x: float  # [rad] joint frame in the parent link frame: rotation about parent x
    mass: float  # [kg]
    com: Vec3  # [m] centre of mass in the link frame
    inertia: Vec3  # [kg m^2] principal moments at the centre of mass, link axes
    capsules: tuple[Capsule, ...] = ()
    boxes: tuple[Box, ...] = ()
    lower: float = -2.0 * math.pi  # [rad] joint position limit
    upper: float = 2.0 * math.pi  # [rad]
    max_velocity: float = math.pi  # [rad/s]
    max_torque: float = 56.0  # [N m]
    kp: float = 500.0  # [N m/rad] MuJoCo position-actuator gain
    armature: float = 0.1  # [kg m^2] reflected rotor inertia (gearbox), MuJoCo only


@dataclass(frozen=True)
class BaseBody:
    """The mobile base: a box on three planar joints (x, y, yaw) at floor level."""

    length: float = 0.990  # [m] Husky A200 external length
    width: float = 0.670  # [m] external width
    height: float = 0.390  # [m] external height (top plate)
    clearance: float = 0.130  # [m] ground clearance (bottom of the chassis)
    mass: float = 50.0  # [kg]
    wheel_radius: float = 0.165  # [m] 330 mm wheels (drawn only)
    wheel_width: float = 0.115  # [m] (drawn only)
    wheelbase: float = 0.512  # [m] front-rear wheel axle distance (drawn only)
    max_speed: float = 1.0  # [m/s]
    # velocity actuators (a stiff damper on the body velocity, a model of the wheel drive)
    kv_linear: float = 10000.0  # [N s/m]
    kv_yaw: float = 3000.0  # [N m s/rad]
    max_force: float = 1500.0  # [N]
    max_yaw_torque: float = 600.0  # [N m]

    @property
    def inertia(self) -> Vec3:
        """Solid-box principal moments about the centre [kg m^2]."""
        m, a, b, c = self.mass, self.length, self.width, self.height - self.clearance
        return (m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12)


@dataclass(frozen=True)
class Gripper:
    """A fixed two-finger gripper on the tool flange; its z axis is the approach direction."""

    palm_half: Vec3 = (0.035, 0.05, 0.03)  # [m] palm box half sizes
    finger_half: Vec3 = (0.012, 0.008, 0.036)  # [m] each finger box
    finger_gap: float = 0.035  # [m] finger centre to tool axis (along tool y)
    grip_depth: float = 0.125  # [m] flange to the grip point along tool z
    mass: float = 0.8  # [kg]


def _cylinder_inertia(mass: float, radius: float, length: float) -> Vec3:
    """Principal moments of a solid cylinder about its centre, axis along local z [kg m^2]."""
    ixx = mass * (3 * radius * radius + length * length) / 12
    return (ixx, ixx, 0.5 * mass * radius * radius)


def _dh_com(origin_next: Vec3, rot_x: float, com_dh: Vec3) -> Vec3:
    """A UR centre of mass given in DH frame i, expressed in the link frame (the joint frame)."""
    c, s = math.cos(rot_x), math.sin(rot_x)
    x, y, z = com_dh
    return (origin_next[0] + x, origin_next[1] + c * y - s * z, origin_next[2] + s * y + c * z)


@dataclass(frozen=True)
class UR10:
    """UR10 (CB3) standard DH parameters, link masses and centres of mass (Universal Robots)."""

    d1: float = 0.1273  # [m]
    a2: float = -0.612  # [m]
    a3: float = -0.5723  # [m]
    d4: float = 0.163941  # [m]
    d5: float = 0.1157  # [m]
    d6: float = 0.0922  # [m]
    masses: tuple[float, ...] = (7.1, 12.7, 4.27, 2.0, 2.0, 0.365)  # [kg]
    # centres of mass in DH frame i [m]
    coms: tuple[Vec3, ...] = (
        (0.021, 0.0, 0.027),
        (0.38, 0.0, 0.158),
        (0.24, 0.0, 0.068),
        (0.0, 0.007, 0.018),
        (0.0, 0.007, 0.018),
        (0.0, 0.0, -0.026),
    )
    max_velocity: tuple[float, ...] = tuple(
        math.radians(v) for v in (120, 120, 180, 180, 180, 180)
    )  # [rad/s]
    max_torque: tuple[float, ...] = (330.0, 330.0, 150.0, 56.0, 56.0, 56.0)  # [N m]
    kp: tuple[float, ...] = (6000.0, 6000.0, 3000.0, 800.0, 800.0, 400.0)  # [N m/rad]


@dataclass(frozen=True)
class Manipulator:
    """Husky base + UR10 on its top plate + gripper; the arm's base axis at ``mount_xy``.

    ``footprint`` replaces the Husky's box as the base's collision outline (a scene's
    ``[robot]`` disc or polygon, between the base's ground clearance and its top plate); None:
    the Husky's 990 x 670 mm box. The Husky's body and wheels are drawn only where they lie
    inside that outline (:attr:`draws_husky`).
    """

    base: BaseBody = field(default_factory=BaseBody)
    arm: UR10 = field(default_factory=UR10)
    gripper: Gripper = field(default_factory=Gripper)
    mount_height: float = 0.390  # [m] UR10 base flange above the floor (Husky top plate)
    mount_xy: tuple[float, float] = (0.0, 0.0)  # [m] UR10 base axis in the base frame
    mount_yaw: float = math.pi  # [rad] so that shoulder_pan = 0 reaches forward (+x of the base)
    footprint: Footprint | None = None  # base collision outline, base frame; None: Husky box

    @property
    def shoulder_height(self) -> float:
        """Height of the shoulder-lift axis above the floor [m]."""
        return self.mount_height + self.arm.d1

    def links(self) -> tuple[Link, ...]:
        """The arm and gripper links below ``base_link`` (the UR10 chain in DH form)."""
        a = self.arm
        # DH: T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i). The link frame of link i is the frame
        # after Rz(q_i); the fixed part Tz(d_i) Tx(a_i) Rx(alpha_i) is the next joint's origin.
        fixed = [
            ((0.0, 0.0, a.d1), math.pi / 2),
            ((a.a2, 0.0, 0.0), 0.0),
            ((a.a3, 0.0, 0.0), 0.0),
            ((0.0, 0.0, a.d4), math.pi / 2),
            ((0.0, 0.0, a.d5), -math.pi / 2),
            ((0.0, 0.0, a.d6), 0.0),
        ]
        caps = [
            (Capsule((0, 0, -0.05), (0, 0, a.d1), 0.075),),
            (Capsule((-0.02, 0, 0.17), (a.a2 + 0.02, 0, 0.17), 0.07),),
            (Capsule((-0.02, 0, 0.045), (a.a3 + 0.02, 0, 0.045), 0.055),),
            (Capsule((0, 0, 0.04), (0, 0, a.d4 - 0.045), 0.05),),
            (Capsule((0, 0, 0.0), (0, 0, a.d5 - 0.03), 0.05),),
            (Capsule((0, 0, 0.0), (0, 0, a.d6 - 0.015), 0.045),),
        ]
        names = ("shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link")
        names += ("wrist_2_link", "wrist_3_link")
        parents = (BASE_FRAME, *names[:-1])
        out = []
        for i in range(6):
            mount = (self.mount_xy[0], self.mount_xy[1], self.mount_height)
            origin, rot = (mount, 0.0) if i == 0 else fixed[i - 1]
            cap = caps[i][0]
            length = float(np.linalg.norm(np.subtract(cap.end, cap.start)))
            mass = a.masses[i]
            out.append(
                Link(
                    name=names[i],
                    parent=parents[i],
                    joint=ARM_JOINTS[i],
                    origin=origin,
                    rotation_x=rot,
                    mass=mass,
                    com=_dh_com(fixed[i][0], fixed[i][1], a.coms[i]),
                    inertia=_cylinder_inertia(mass, cap.radius, length),
                    capsules=caps[i],
                    max_velocity=a.max_velocity[i],
                    max_torque=a.max_torque[i],
                    kp=a.kp[i],
                    armature=0.5 if i < 3 else 0.1,
                )
            )
        g = self.gripper
        fz = g.palm_half[2] * 2
        out.append(
            Link(
                name="gripper",
                parent="wrist_3_link",
                joint=None,
                origin=fixed[5][0],
                rotation_x=0.0,
                mass=g.mass,
                com=(0.0, 0.0, g.palm_half[2]),
                inertia=(2e-3, 2e-3, 2e-3),
                boxes=(
                    Box((0.0, 0.0, g.palm_half[2]), g.palm_half),
                    Box((0.0, g.finger_gap, fz + g.finger_half[2]), g.finger_half),
                    Box((0.0, -g.finger_gap, fz + g.finger_half[2]), g.finger_half),
                ),
            )
        )
        return tuple(out)

    @property
    def grip_offset(self) -> Vec3:
        """Grip point in the gripper link frame [m]."""
        return (0.0, 0.0, self.gripper.grip_depth)

    def husky_box(self) -> Box:
        """The Husky chassis between ground clearance and top plate [m]."""
        b = self.base
        h = (b.height - b.clearance) / 2
        return Box((0.0, 0.0, b.clearance + h), (b.length / 2, b.width / 2, h))

    def base_box(self) -> Box:
        """The box that holds the base's collision outline (the Husky box without a footprint);
        Pinocchio's self-collision model and the base's inertia use it [m]."""
        hb = self.husky_box()
        fp = self.footprint
        if fp is None:
            return hb
        v = fp.array if not fp.is_disc else fp.radius * np.array([[-1.0, -1.0], [1.0, 1.0]])
        lo, hi = v.min(axis=0), v.max(axis=0)
        c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
        return Box(
            (float(c[0]), float(c[1]), hb.center[2]), (float(h[0]), float(h[1]), hb.half_size[2])
        )

    @property
    def base_inertia(self) -> Vec3:
        """Solid-box principal moments of the base's mass about the centre of :meth:`base_box`."""
        m = self.base.mass
        a, b, c = (2.0 * h for h in self.base_box().half_size)
        return (m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12)

    @property
    def draws_husky(self) -> bool:
        """Whether the Husky's body and wheels lie inside the collision outline (so are drawn)."""
        if self.footprint is None:
            return True
        corners = self.box_outline.array
        fp = self.footprint
        if fp.is_disc:
            return bool(np.all(np.hypot(corners[:, 0], corners[:, 1]) <= fp.radius + 1e-9))
        v = fp.array
        e = np.roll(v, -1, axis=0) - v
        for p in corners:
            if np.any(e[:, 0] * (p[1] - v[:, 1]) - e[:, 1] * (p[0] - v[:, 0]) < -1e-9):
                return False
        return True

    @property
    def box_outline(self) -> Footprint:
        """The Husky base box seen from above, counter-clockwise from the front left [m]."""
        hx, hy = self.base.length / 2, self.base.width / 2
        return Footprint.polygon([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])

    @property
    def outline(self) -> Footprint:
        """The base's collision outline seen from above: ``footprint``, or the Husky's box."""
        return self.box_outline if self.footprint is None else self.footprint

    @property
    def footprint_radius(self) -> float:
        """Half-diagonal of the base footprint: the smallest disc that holds the base [m]."""
        return math.hypot(self.base.length, self.base.width) / 2


HUSKY_UR10 = Manipulator()

# Postures of the six arm joints [rad]: "ready" carries the gripper forward at handle height (the
# seed of the reach band, doorway.robots.reach_postures); "stowed" raises the upper arm and folds
# the forearm down along it with the hand turned in, for driving: every collision capsule within
# 0.27 m of the arm's base axis and 1.17 m of the floor (the "ready" posture reaches 0.57 m out,
# past most bases' outlines, and swept walls as the base turned).
READY = (0.0, -2.0, 1.9, 0.1, 1.5708, 0.0)
STOWED = (0.0, -1.7, 2.9, 1.0, -1.5708, 0.0)


# ---- writers ---------------------------------------------------------------------------------


def _f(v: float) -> str:
    return repr(float(v))


def _vec(v: tuple[float, ...] | np.ndarray) -> str:
    return " ".join(_f(x) for x in v)


def _rx_quat(angle: float) -> Quat:
    return (math.cos(angle / 2), math.sin(angle / 2), 0.0, 0.0)


def _capsule_pose(c: Capsule) -> tuple[np.ndarray, np.ndarray, float]:
    """Centre, rotation (local z along the segment) and half-length of a capsule."""
    p0, p1 = np.asarray(c.start, float), np.asarray(c.end, float)
    axis = p1 - p0
    half = float(np.linalg.norm(axis)) / 2
    z = axis / (2 * half)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return (p0 + p1) / 2, np.column_stack([x, y, z]), half


def robot_mjcf(m: Manipulator = HUSKY_UR10, *, gravity_compensation: bool = True) -> str:
    """The robot's ``<body>`` tree for a MuJoCo ``<worldbody>`` (base joints at the floor origin).

    The base's collision geom is its outline between ground clearance and top plate: the Husky
    box without a footprint, a box for an axis-aligned rectangle, a cylinder for a disc, else the
    convex prism ``base_prism`` of :func:`robot_assets_mjcf` (which the caller puts into
    ``<asset>``). Geoms of the base and arm get class ``robot``, the gripper's class
    ``gripper``; the caller's ``<default>`` section (see :mod:`doorway.world`) gives those
    classes their contact bits.
    """
    b = m.base
    bx = m.base_box()
    gc = ' gravcomp="1"' if gravity_compensation else ""
    lines = [
        f'<body name="{BASE_FRAME}" pos="0 0 0">',
        '  <joint name="base_x" type="slide" axis="1 0 0" damping="0"/>',
        '  <joint name="base_y" type="slide" axis="0 1 0" damping="0"/>',
        '  <joint name="base_yaw" type="hinge" axis="0 0 1" damping="0"/>',
        f'  <inertial pos="{_vec(bx.center)}" mass="{_f(b.mass)}" '
        f'diaginertia="{_vec(m.base_inertia)}"/>',
        "  " + _base_collision_geom(m),
        f'  <site name="base_center" pos="0 0 {_f(m.mount_height)}" size="0.02"/>',
    ]
    for sx in (-1, 1) if m.draws_husky else ():
        for sy in (-1, 1):
            pos = (sx * b.wheelbase / 2, sy * (b.width / 2 - b.wheel_width / 2), b.wheel_radius)
            lines.append(
                f'  <geom class="visual" type="cylinder" pos="{_vec(pos)}" quat="0.7071068 '
                f'0.7071068 0 0" size="{_f(b.wheel_radius)} {_f(b.wheel_width / 2)}" '
                'rgba="0.1 0.1 0.1 1"/>'
            )
    depth = 1
    for link in m.links():
        ind = "  " * depth
        if link.joint is None:
            pos, quat = link.origin, _rx_quat(link.rotation_x)
        elif link.parent == BASE_FRAME:
            pos, quat = (
                link.origin,
                (math.cos(m.mount_yaw / 2), 0.0, 0.0, math.sin(m.mount_yaw / 2)),
            )
        else:
            pos, quat = link.origin, _rx_quat(link.rotation_x)
        lines.append(f'{ind}<body name="{link.name}" pos="{_vec(pos)}" quat="{_vec(quat)}"{gc}>')
        ind2 = ind + "  "
        lines.append(
            f'{ind2}<inertial pos="{_vec(link.com)}" mass="{_f(link.mass)}" '
            f'diaginertia="{_vec(link.inertia)}"/>'
        )
        if link.joint is not None:
            lines.append(
                f'{ind2}<joint name="{link.joint}" type="hinge" axis="0 0 1" '
                f'range="{_f(link.lower)} {_f(link.upper)}" armature="{_f(link.armature)}" '
                f'damping="1" actuatorfrcrange="{_f(-link.max_torque)} {_f(link.max_torque)}"/>'
            )
        cls = "gripper" if link.name == "gripper" else "robot"
        for k, c in enumerate(link.capsules):
            lines.append(
                f'{ind2}<geom name="{link.name}_c{k}" class="{cls}" type="capsule" '
                f'fromto="{_vec(c.start)} {_vec(c.end)}" size="{_f(c.radius)}" '
                'rgba="0.6 0.65 0.7 1"/>'
            )
        for k, bb in enumerate(link.boxes):
            lines.append(
                f'{ind2}<geom name="{link.name}_b{k}" class="{cls}" type="box" '
                f'pos="{_vec(bb.center)}" size="{_vec(bb.half_size)}" rgba="0.25 0.25 0.3 1"/>'
            )
        if link.name == "gripper":
            lines.append(
                f'{ind2}<site name="{GRIP_FRAME}" pos="{_vec(m.grip_offset)}" size="0.012" '
                'rgba="1 0 0 1"/>'
            )
        depth += 1
    for d in range(depth - 1, -1, -1):
        lines.append("  " * d + "</body>")
    return "\n".join(lines)


def _rectangle(fp: Footprint) -> bool:
    """An axis-aligned rectangle (drawn and simulated as a box)."""
    if fp.is_disc or len(fp.vertices) != 4:
        return False
    v = fp.array
    return all(np.unique(np.round(v[:, k], 9)).size == 2 for k in (0, 1))


def _prism_vertices(m: Manipulator) -> np.ndarray:
    """(2n, 3) corners of the footprint's prism between ground clearance and top plate [m]."""
    assert m.footprint is not None
    v = m.footprint.array
    lo, hi = m.base.clearance, m.base.height
    return np.vstack([np.column_stack([v, np.full(len(v), z)]) for z in (lo, hi)])


def robot_assets_mjcf(m: Manipulator = HUSKY_UR10) -> str:
    """``<asset>`` entries of the robot: the base's convex prism for a general polygon outline."""
    fp = m.footprint
    if fp is None or fp.is_disc or _rectangle(fp):
        return ""
    return f'<mesh name="base_prism" vertex="{_vec(_prism_vertices(m).ravel())}"/>'


def _base_collision_geom(m: Manipulator) -> str:
    fp = m.footprint
    color = 'rgba="0.85 0.7 0.1 1"'
    if fp is None or _rectangle(fp):
        bx = m.base_box()
        return (
            f'<geom name="base_box" class="robot" type="box" pos="{_vec(bx.center)}" '
            f'size="{_vec(bx.half_size)}" {color}/>'
        )
    hb = m.husky_box()
    if fp.is_disc:
        return (
            f'<geom name="base_disc" class="robot" type="cylinder" pos="{_vec(hb.center)}" '
            f'size="{_f(fp.radius)} {_f(hb.half_size[2])}" {color}/>'
        )
    return f'<geom name="base_prism" class="robot" type="mesh" mesh="base_prism" {color}/>'


def robot_actuators_mjcf(m: Manipulator = HUSKY_UR10) -> str:
    """Actuators: body-frame velocity actuators on the base, position servos on the arm joints.

    The base actuators act through the ``base_center`` site, so their gear directions are the
    base's forward, lateral and yaw axes. For a differential drive the lateral one is held at
    zero velocity (a stiff damper: the wheels' no-slip); for an omni base it is commanded.
    """
    b = m.base
    lines = [
        f'<velocity name="drive_forward" site="base_center" gear="1 0 0 0 0 0" '
        f'kv="{_f(b.kv_linear)}" forcerange="{_f(-b.max_force)} {_f(b.max_force)}" '
        'forcelimited="true"/>',
        f'<velocity name="drive_lateral" site="base_center" gear="0 1 0 0 0 0" '
        f'kv="{_f(b.kv_linear)}" forcerange="{_f(-b.max_force)} {_f(b.max_force)}" '
        'forcelimited="true"/>',
        f'<velocity name="drive_yaw" site="base_center" gear="0 0 0 0 0 1" '
        f'kv="{_f(b.kv_yaw)}" forcerange="{_f(-b.max_yaw_torque)} {_f(b.max_yaw_torque)}" '
        'forcelimited="true"/>',
    ]
    for link in m.links():
        if link.joint is None:
            continue
        lines.append(
            f'<position name="{link.joint}" joint="{link.joint}" kp="{_f(link.kp)}" '
            f'dampratio="1" ctrlrange="{_f(link.lower)} {_f(link.upper)}"/>'
        )
    return "\n".join(lines)


def _rpy_from_matrix(R: np.ndarray) -> Vec3:
    """URDF roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation matrix [rad]."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    roll = math.atan2(R[2, 1], R[2, 2])
    yaw = math.atan2(R[1, 0], R[0, 0])
    return (roll, pitch, yaw)


def robot_urdf(m: Manipulator = HUSKY_UR10) -> str:
    """The robot as URDF: planar base joints (x, y prismatic; yaw revolute), then the arm.

    Visual and collision elements are left out: Pinocchio's collision model is built from the
    same description by :func:`pinocchio_models`.
    """
    b = m.base
    big = 1.0e3  # [m or rad] the base joints are unbounded; URDF needs numbers

    def inertial(mass: float, com: Vec3, inertia: Vec3) -> str:
        return (
            f'<inertial><origin xyz="{_vec(com)}" rpy="0 0 0"/><mass value="{_f(mass)}"/>'
            f'<inertia ixx="{_f(inertia[0])}" ixy="0" ixz="0" iyy="{_f(inertia[1])}" iyz="0" '
            f'izz="{_f(inertia[2])}"/></inertial>'
        )

    tiny = inertial(1e-3, (0, 0, 0), (1e-6, 1e-6, 1e-6))
    parts = [
        '<?xml version="1.0"?>',
        '<robot name="husky_ur10">',
        '<link name="world"/>',
        f'<link name="base_x_link">{tiny}</link>',
        f'<link name="base_y_link">{tiny}</link>',
        f'<link name="{BASE_FRAME}">{inertial(b.mass, m.base_box().center, m.base_inertia)}</link>',
    ]
    for name, parent, child, jtype, axis in (
        ("base_x", "world", "base_x_link", "prismatic", "1 0 0"),
        ("base_y", "base_x_link", "base_y_link", "prismatic", "0 1 0"),
        ("base_yaw", "base_y_link", BASE_FRAME, "revolute", "0 0 1"),
    ):
        vel = b.max_speed if jtype == "prismatic" else 2.0
        parts.append(
            f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="{axis}"/>'
            f'<limit lower="{-big}" upper="{big}" effort="1000" velocity="{_f(vel)}"/></joint>'
        )
    for link in m.links():
        parts.append(
            f'<link name="{link.name}">{inertial(link.mass, link.com, link.inertia)}</link>'
        )
        if link.parent == BASE_FRAME:
            rpy: Vec3 = (0.0, 0.0, m.mount_yaw)
        else:
            rpy = (link.rotation_x, 0.0, 0.0)
        jtype = "fixed" if link.joint is None else "revolute"
        jname = link.joint or f"{link.name}_fixed"
        limit = (
            ""
            if link.joint is None
            else f'<axis xyz="0 0 1"/><limit lower="{_f(link.lower)}" upper="{_f(link.upper)}" '
            f'effort="{_f(link.max_torque)}" velocity="{_f(link.max_velocity)}"/>'
        )
        parts.append(
            f'<joint name="{jname}" type="{jtype}"><parent link="{link.parent}"/>'
            f'<child link="{link.name}"/><origin xyz="{_vec(link.origin)}" rpy="{_vec(rpy)}"/>'
            f"{limit}</joint>"
        )
    parts.append(
        f'<link name="{GRIP_FRAME}"/><joint name="grip_fixed" type="fixed">'
        f'<parent link="gripper"/><child link="{GRIP_FRAME}"/>'
        f'<origin xyz="{_vec(m.grip_offset)}" rpy="0 0 0"/></joint>'
    )
    parts.append("</robot>")
    return "\n".join(parts)


def pinocchio_models(m: Manipulator = HUSKY_UR10):  # -> (pin.Model, pin.GeometryModel)
    """Pinocchio model from :func:`robot_urdf` and a collision model of capsules and boxes.

    The collision model holds the base box and every arm capsule and gripper box, with the
    self-collision pairs the arm can actually reach: the forearm, wrists and gripper against the
    base box, and the gripper against the upper arm.
    """
    import coal
    import pinocchio as pin

    model = pin.buildModelFromXML(robot_urdf(m))
    geom = pin.GeometryModel()

    def add(name: str, link: str, shape, placement: pin.SE3) -> int:
        frame = model.getFrameId(link)
        joint = model.frames[frame].parentJoint
        placement = model.frames[frame].placement * placement
        obj = pin.GeometryObject(name, joint, frame, placement, shape)
        return geom.addGeometryObject(obj)

    bx = m.base_box()
    ids: dict[str, int] = {
        "base_box": add(
            "base_box",
            BASE_FRAME,
            coal.Box(*(2 * np.asarray(bx.half_size))),
            pin.SE3(np.eye(3), np.asarray(bx.center)),
        )
    }
    for link in m.links():
        for k, c in enumerate(link.capsules):
            centre, R, half = _capsule_pose(c)
            name = f"{link.name}_c{k}"
            ids[name] = add(name, link.name, coal.Capsule(c.radius, 2 * half), pin.SE3(R, centre))
        for k, bb in enumerate(link.boxes):
            name = f"{link.name}_b{k}"
            shape = coal.Box(*(2 * np.asarray(bb.half_size)))
            ids[name] = add(name, link.name, shape, pin.SE3(np.eye(3), np.asarray(bb.center)))
    pairs = [
        ("base_box", "forearm_link_c0"),
        ("base_box", "wrist_1_link_c0"),
        ("base_box", "wrist_2_link_c0"),
        ("base_box", "gripper_b0"),
        ("upper_arm_link_c0", "gripper_b0"),
    ]
    for a, b in pairs:
        geom.addCollisionPair(pin.CollisionPair(ids[a], ids[b]))
    return model, geom
