"""Scene shapes: the world, the door and the robot as boxes, cylinders and spheres with poses.

The one geometric description the HTML replay and the viser viewer draw. The robot's shapes are
read from its URDF (:func:`doorway.export.robot_files.robot_urdf_with_geometry`, the
``<visual>`` elements), the link poses over time from the TF tree of :mod:`.frames`.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from ..manipulator import BASE_FRAME, HUSKY_UR10, Manipulator
from ..scene import Scene
from ..world import WorldSettings
from . import frames as fr
from .replay import Replay
from .robot_files import robot_urdf_with_geometry


@dataclass(frozen=True)
class Shape:
    """``kind`` "box" (``size`` = full x, y, z), "cylinder" (radius, length along local z) or
    "sphere" (radius), at pose ``T`` (4x4) in its frame; ``color`` RGB in [0, 1]."""

    kind: str
    size: tuple[float, ...]  # [m]
    T: np.ndarray
    color: tuple[float, float, float]

    def to_json(self) -> dict:
        return {
            "type": self.kind,
            "size": [round(float(v), 5) for v in self.size],
            "T": [round(float(v), 5) for v in self.T[:3, :].ravel()],
            "color": [round(float(c), 3) for c in self.color],
        }


def _pose(xyz, yaw: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = fr.rot_z(yaw)
    T[:3, 3] = xyz
    return T


def _rpy_matrix(r: float, p: float, y: float) -> np.ndarray:
    cr, sr, cp, sp = math.cos(r), math.sin(r), math.cos(p), math.sin(p)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    return fr.rot_z(y) @ ry @ rx


def world_shapes(scene: Scene, w: WorldSettings | None = None) -> list[Shape]:
    """Walls and obstacles in the map frame."""
    w = w or WorldSettings()
    out = []
    for a, b in scene.wall_segments:
        length = math.hypot(b[0] - a[0], b[1] - a[1])
        yaw = math.atan2(b[1] - a[1], b[0] - a[0])
        T = _pose(((a[0] + b[0]) / 2, (a[1] + b[1]) / 2, w.wall_height / 2), yaw)
        out.append(
            Shape("box", (length, scene.wall_thickness, w.wall_height), T, (0.82, 0.8, 0.76))
        )
    for o in scene.obstacles:
        T = _pose((o.center[0], o.center[1], w.obstacle_height / 2))
        out.append(Shape("cylinder", (o.radius, w.obstacle_height), T, (0.55, 0.3, 0.3)))
    return out


def door_shapes(scene: Scene, w: WorldSettings | None = None) -> list[Shape]:
    """The panel and the handle in the ``door_panel`` frame."""
    w = w or WorldSettings()
    d = scene.door
    panel = Shape(
        "box",
        (d.width - 0.02, d.thickness, w.door_height),
        _pose((d.width / 2, 0.0, w.door_height / 2 + 0.01)),
        (0.62, 0.44, 0.27),
    )
    out = [panel]
    for face in d.handle_faces:  # a bar on each face that has one ([door] handles)
        side = scene.start_side * (1 if face == "start_side" else -1)
        T = _pose((d.handle_distance, side * d.handle_offset, d.handle_height))
        out.append(Shape("cylinder", (0.015, 0.12), T, (0.8, 0.8, 0.85)))
    return out


def robot_shapes(robot: Manipulator = HUSKY_UR10) -> dict[str, list[Shape]]:
    """Each link's visual shapes from the robot's URDF, in the link frame."""
    root = ET.fromstring(robot_urdf_with_geometry(robot))
    out: dict[str, list[Shape]] = {}
    for link in root.iter("link"):
        shapes = []
        for vis in link.iter("visual"):
            origin = vis.find("origin")
            T = np.eye(4)
            T[:3, 3] = [float(v) for v in origin.get("xyz").split()]
            T[:3, :3] = _rpy_matrix(*(float(v) for v in origin.get("rpy").split()))
            geom = next(iter(vis.find("geometry")))
            rgba = vis.find("material/color").get("rgba").split()
            colour = tuple(float(c) for c in rgba[:3])
            if geom.tag == "box":
                size = tuple(float(v) for v in geom.get("size").split())
            elif geom.tag == "cylinder":
                size = (float(geom.get("radius")), float(geom.get("length")))
            else:
                size = (float(geom.get("radius")),)
            shapes.append(Shape(geom.tag, size, T, colour))  # type: ignore[arg-type]
        if shapes:
            out[link.get("name")] = shapes
    return out


def link_poses(
    scene: Scene, replay: Replay, k: int, robot: Manipulator = HUSKY_UR10
) -> dict[str, np.ndarray]:
    """World (map) pose of every robot link and of the door panel at sample ``k``."""
    x, y, th = (float(v) for v in replay.base[k])
    poses = {BASE_FRAME: fr.base_transform(x, y, th).matrix}
    for t in fr.arm_transforms(replay.arm[k], robot):
        poses[t.child] = poses[t.parent] @ t.matrix
    hinge = fr.hinge_transform(scene).matrix
    poses[fr.PANEL_FRAME] = hinge @ fr.panel_transform(scene, float(replay.door[k])).matrix
    return poses
