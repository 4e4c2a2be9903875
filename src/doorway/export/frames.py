"""Frames: the TF tree of the robot and the door, computed from the robot description.

The frame names are the URDF's link names (:func:`doorway.manipulator.robot_urdf`), so a ROS tool
that draws the robot from ``/robot_description`` finds every link in ``/tf``:

``map -> base_link -> shoulder_link -> ... -> wrist_3_link -> gripper -> grip`` and
``map -> door_hinge -> door_panel``. ``door_hinge`` is the hinge axis on the floor with its x axis
along the closed panel; ``door_panel`` turns about its z axis by the hinge angle (the MuJoCo
``door`` body's frame).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..manipulator import BASE_FRAME, GRIP_FRAME, HUSKY_UR10, Manipulator
from ..scene import Scene

MAP_FRAME = "map"
HINGE_FRAME = "door_hinge"
PANEL_FRAME = "door_panel"
HINGE_JOINT = "door_hinge"


@dataclass(frozen=True)
class Transform:
    """``child``'s pose in ``parent``'s frame: translation [m] and rotation matrix."""

    parent: str
    child: str
    translation: np.ndarray  # (3,) [m]
    rotation: np.ndarray  # (3, 3)

    @property
    def matrix(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = self.rotation
        T[:3, 3] = self.translation
        return T

    @property
    def quaternion(self) -> tuple[float, float, float, float]:
        """(x, y, z, w), the ROS order."""
        return quaternion_xyzw(self.rotation)


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def quaternion_xyzw(R: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w) of a rotation matrix, w >= 0."""
    m = np.asarray(R, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = (
            (m[2, 1] - m[1, 2]) / s,
            (m[0, 2] - m[2, 0]) / s,
            (m[1, 0] - m[0, 1]) / s,
            0.25 * s,
        )
    else:
        i = int(np.argmax([m[0, 0], m[1, 1], m[2, 2]]))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        v = [0.0, 0.0, 0.0]
        v[i] = 0.25 * s
        v[j] = (m[j, i] + m[i, j]) / s
        v[k] = (m[k, i] + m[i, k]) / s
        q = (v[0], v[1], v[2], (m[k, j] - m[j, k]) / s)
    q_arr = np.asarray(q) / np.linalg.norm(q)
    if q_arr[3] < 0:
        q_arr = -q_arr
    return tuple(float(v) for v in q_arr)  # type: ignore[return-value]


def arm_transforms(q_arm: np.ndarray, robot: Manipulator = HUSKY_UR10) -> list[Transform]:
    """Every link's pose in its parent link, ``base_link`` down to ``grip``, at joints ``q_arm``.

    The same chain as the URDF: the joint origin (translation, then the fixed rotation), then the
    revolute joint about the link's z axis.
    """
    out = []
    i = 0
    for link in robot.links():
        fixed = rot_z(robot.mount_yaw) if link.parent == BASE_FRAME else rot_x(link.rotation_x)
        if link.joint is not None:
            fixed = fixed @ rot_z(float(q_arm[i]))
            i += 1
        out.append(Transform(link.parent, link.name, np.asarray(link.origin, float), fixed))
    out.append(Transform("gripper", GRIP_FRAME, np.asarray(robot.grip_offset, float), np.eye(3)))
    return out


def base_transform(x: float, y: float, theta: float) -> Transform:
    return Transform(MAP_FRAME, BASE_FRAME, np.array([x, y, 0.0]), rot_z(theta))


def hinge_transform(scene: Scene) -> Transform:
    hx, hy = scene.door.hinge
    yaw = scene.door.closed_angle
    return Transform(MAP_FRAME, HINGE_FRAME, np.array([hx, hy, 0.0]), rot_z(yaw))


def panel_transform(scene: Scene, door_angle: float) -> Transform:
    """The panel at absolute angle ``door_angle`` [rad] in the hinge frame."""
    return Transform(
        HINGE_FRAME, PANEL_FRAME, np.zeros(3), rot_z(door_angle - scene.door.closed_angle)
    )


def is_static(t: Transform, robot: Manipulator = HUSKY_UR10) -> bool:
    """Whether a transform of :func:`arm_transforms` never changes (a fixed joint)."""
    fixed = {link.name for link in robot.links() if link.joint is None} | {GRIP_FRAME}
    return t.child in fixed


def compose(transforms: list[Transform], target: str, root: str = MAP_FRAME) -> np.ndarray:
    """4x4 pose of ``target`` in ``root`` from a list of parent-child transforms (a tree)."""
    by_child = {t.child: t for t in transforms}
    T = np.eye(4)
    frame = target
    while frame != root:
        if frame not in by_child:
            raise KeyError(f"frame {frame!r} has no parent in the tree (root {root!r})")
        t = by_child[frame]
        T = t.matrix @ T
        frame = t.parent
    return T
