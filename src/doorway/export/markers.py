"""Markers: the scene as ``visualization_msgs/Marker`` dicts (walls, door, obstacles, footprint).

:func:`footprint_outline` is the one place that says what the base's footprint is; the MCAP
markers, the GIF and the HTML replay all draw it from there.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..manipulator import BASE_FRAME, HUSKY_UR10, Manipulator
from ..scene import Scene
from ..world import WorldSettings
from . import frames as fr

ADD, DELETE = 0, 2
ARROW, CUBE, CYLINDER, LINE_STRIP = 0, 1, 3, 4


def footprint_outline(scene: Scene, robot: Manipulator = HUSKY_UR10) -> np.ndarray:
    """(M, 2) outline of the scene's base footprint in the base frame [m], counter-clockwise:
    the polygon, or 48 points round a disc."""
    del robot  # the scene's own robot decides the shape
    return scene.robot.shape.world_vertices(0.0, 0.0, 0.0)


def _colour(r: float, g: float, b: float, a: float = 1.0) -> dict[str, float]:
    return {"r": r, "g": g, "b": b, "a": a}


def _marker(ns: str, mid: int, kind: int, frame: str, **kw: Any) -> dict[str, Any]:
    m: dict[str, Any] = {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": frame},
        "ns": ns,
        "id": mid,
        "type": kind,
        "action": ADD,
        "pose": {
            "position": {"x": 0.0, "y": 0.0, "z": 0.0},
            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
        },
        "scale": {"x": 1.0, "y": 1.0, "z": 1.0},
        "color": _colour(1, 1, 1),
        "frame_locked": frame != fr.MAP_FRAME,
    }
    m.update(kw)
    return m


def _pose(x: float, y: float, z: float, yaw: float = 0.0) -> dict[str, Any]:
    return {
        "position": {"x": x, "y": y, "z": z},
        "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)},
    }


def _points(xy: np.ndarray, z: float, close: bool = True) -> list[dict[str, float]]:
    pts = [{"x": float(x), "y": float(y), "z": z} for x, y in xy]
    return [*pts, pts[0]] if close else pts


def _handle_extent(scene: Scene) -> tuple[float, float]:
    """Centre (panel frame y) and length [m] of the handle marker: from bar to bar across the
    panel, or from the panel to the start side's bar when only that face has one."""
    d = scene.door
    if d.has_handle("goal_side"):
        return 0.0, 2.0 * d.handle_offset
    return 0.5 * scene.start_side * d.handle_offset, d.handle_offset


def scene_markers(
    scene: Scene, robot: Manipulator = HUSKY_UR10, world: WorldSettings | None = None
) -> list[dict[str, Any]]:
    """Walls, door panel and handle (on the panel frame), obstacles, start, goal, footprint."""
    w = world or WorldSettings()
    out = []
    for i, (a, b) in enumerate(scene.wall_segments):
        length = math.hypot(b[0] - a[0], b[1] - a[1])
        yaw = math.atan2(b[1] - a[1], b[0] - a[0])
        pose = _pose((a[0] + b[0]) / 2, (a[1] + b[1]) / 2, w.wall_height / 2, yaw)
        scale = {"x": length, "y": scene.wall_thickness, "z": w.wall_height}
        out.append(
            _marker(
                "walls",
                i,
                CUBE,
                fr.MAP_FRAME,
                pose=pose,
                scale=scale,
                color=_colour(0.82, 0.8, 0.76),
            )
        )
    door = scene.door
    handle_y, handle_span = _handle_extent(scene)
    out.append(
        _marker(
            "door",
            0,
            CUBE,
            fr.PANEL_FRAME,
            pose=_pose(door.width / 2, 0.0, w.door_height / 2 + 0.01),
            scale={"x": door.width - 0.02, "y": door.thickness, "z": w.door_height},
            color=_colour(0.62, 0.44, 0.27),
        )
    )
    out.append(
        _marker(
            "door",
            1,
            CYLINDER,
            fr.PANEL_FRAME,
            # across the panel from bar to bar, or from the panel to the start side's only bar
            pose=_pose(door.handle_distance, handle_y, door.handle_height),
            scale={"x": 0.03, "y": handle_span + 0.03, "z": 0.12},
            color=_colour(0.8, 0.8, 0.85),
        )
    )
    for i, o in enumerate(scene.obstacles):
        out.append(
            _marker(
                "obstacles",
                i,
                CYLINDER,
                fr.MAP_FRAME,
                pose=_pose(o.center[0], o.center[1], w.obstacle_height / 2),
                scale={"x": 2 * o.radius, "y": 2 * o.radius, "z": w.obstacle_height},
                color=_colour(0.55, 0.3, 0.3),
            )
        )
    poses = ((scene.start, _colour(0.2, 0.6, 1)), (scene.goal, _colour(0, 0.7, 0.2)))
    for i, (p, col) in enumerate(poses):
        out.append(
            _marker(
                "poses",
                i,
                ARROW,
                fr.MAP_FRAME,
                pose=_pose(p.x, p.y, 0.02, p.heading),
                scale={"x": 0.5, "y": 0.06, "z": 0.06},
                color=col,
            )
        )
    out.append(
        _marker(
            "footprint",
            0,
            LINE_STRIP,
            BASE_FRAME,
            scale={"x": 0.02, "y": 0.0, "z": 0.0},
            points=_points(footprint_outline(scene, robot), 0.01),
            color=_colour(0.9, 0.6, 0.0),
        )
    )
    return out


def state_markers(scene: Scene, t_s: float, grasped: bool, first: bool) -> list[dict[str, Any]]:
    """The reach annulus ``[r_min, r_max]`` around the base while grasping (deleted otherwise)."""
    del t_s
    out = []
    for i, r in enumerate((scene.robot.r_min, scene.robot.r_max)):
        if not grasped:
            if not first:
                out.append(_marker("reach", i, LINE_STRIP, BASE_FRAME, action=DELETE))
            continue
        a = np.linspace(0.0, 2 * math.pi, 65)[:-1]
        ring = np.column_stack([r * np.cos(a), r * np.sin(a)])
        out.append(
            _marker(
                "reach",
                i,
                LINE_STRIP,
                BASE_FRAME,
                scale={"x": 0.015, "y": 0, "z": 0},
                points=_points(ring, 0.02),
                color=_colour(0.2, 0.7, 0.3, 0.8),
            )
        )
    return out
