"""Static view: a self-contained HTML file that replays a plan or a run in 3-D, offline.

One file, no server, nothing fetched: the scene's shapes, the robot's shapes (from its URDF) and
the world pose of every link at every frame are embedded as JSON next to a small script
(``static_view.js``, part of doorway) that draws them on a ``<canvas>`` with its own perspective
projection (painter's algorithm), with a time slider, a play button, the planned and executed
base paths and the contact schedule. Drag to orbit, wheel to zoom; ``#t=SECONDS`` in the URL
opens it at that time (the screenshot check uses it).
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import numpy as np

from ..manipulator import HUSKY_UR10, Manipulator
from ..scene import Scene
from .frames import PANEL_FRAME
from .replay import Replay
from .scene_shapes import door_shapes, link_poses, robot_shapes, world_shapes

MAX_FRAMES = 400  # frames embedded; longer replays are subsampled evenly


def view_data(
    scene: Scene, replay: Replay, robot: Manipulator = HUSKY_UR10, max_frames: int = MAX_FRAMES
) -> dict:
    """The JSON the page draws: shapes by frame name, per-frame poses, paths, contacts."""
    idx = np.unique(np.linspace(0, len(replay.t) - 1, min(max_frames, len(replay.t))).round())
    idx = idx.astype(int)
    shapes = robot_shapes(robot)
    names = [*shapes, PANEL_FRAME]
    poses: dict[str, list[list[float]]] = {n: [] for n in names}
    for k in idx:
        pk = link_poses(scene, replay, int(k), robot)
        for n in names:
            poses[n].append([round(float(v), 4) for v in pk[n][:3, :].ravel()])
    door = scene.door
    door_centre = np.asarray(door.hinge) + 0.5 * door.width * np.asarray(
        door.direction(door.closed_angle)
    )
    world = [s.to_json() for s in world_shapes(scene)]
    for w in world:  # see-through walls: the robot behind them stays visible
        w["alpha"] = 0.45
    return {
        "scene": scene.name,
        "source": replay.source,
        "t": [round(float(replay.t[k]), 3) for k in idx],
        "door_deg": [
            round(float(np.degrees(replay.door[k] - scene.door.closed_angle)), 1) for k in idx
        ],
        "grasped": [bool(replay.grasped[k]) for k in idx],
        "world": world,
        "frames": {
            **{n: [s.to_json() for s in v] for n, v in shapes.items()},
            PANEL_FRAME: [s.to_json() for s in door_shapes(scene)],
        },
        "poses": poses,
        "plan_path": np.round(replay.plan_path[:, 1:3], 3).tolist(),
        "exec_path": np.round(replay.base[idx, :2], 3).tolist(),
        "contacts": replay.contacts,
        "goal": [scene.goal.x, scene.goal.y],
        "start": [scene.start.x, scene.start.y],
        "door_centre": [float(v) for v in door_centre],
    }


def render_html(scene: Scene, replay: Replay, robot: Manipulator = HUSKY_UR10) -> str:
    folder = resources.files("doorway") / "export"
    template = (folder / "static_view.html").read_text(encoding="utf-8")
    script = (folder / "static_view.js").read_text(encoding="utf-8")
    data = json.dumps(view_data(scene, replay, robot), separators=(",", ":"))
    data = data.replace("</", "<\\/")  # no "</script>" inside the data
    return (
        template.replace("__TITLE__", f"doorway: {scene.name} ({replay.source})")
        .replace("/*__DATA__*/", data)
        .replace("/*__SCRIPT__*/", script)
    )


def write_html(
    path: str | Path, scene: Scene, replay: Replay, robot: Manipulator | None = None
) -> Path:
    if robot is None:
        from ..world import scene_manipulator

        robot = scene_manipulator(scene)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(render_html(scene, replay, robot), encoding="utf-8")
    return path
