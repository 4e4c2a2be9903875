"""Viewer: the 3-D replay in the browser with viser (extra ``doorway[view]``).

:func:`serve` runs a viser server (http://localhost:PORT) with the walls, obstacles, the door on
its hinge, the robot's meshes built from its URDF (``viser.extras.ViserUrdf``), the planned and
executed base paths, a time slider, a play button and the contact schedule.
The offline page (``doorway view --export``) is :mod:`.static_view`, which needs no viser.
"""

from __future__ import annotations

import io
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..exceptions import DoorwayError
from ..scene import Scene
from . import frames as fr
from .replay import Replay
from .robot_files import robot_urdf_with_geometry
from .scene_shapes import door_shapes, world_shapes

PLAN_COLOUR = (217, 95, 2)
EXEC_COLOUR = (106, 61, 154)


def _imports():
    try:
        import viser
        import yourdfpy
        from viser.extras import ViserUrdf
    except ImportError as exc:
        raise DoorwayError(
            f"doorway view needs the 'view' extra ({exc.name} is missing); install it with: "
            "pip install 'doorway[view]' (or write a static page with --export FILE.html)"
        ) from exc
    return viser, yourdfpy, ViserUrdf


def _wxyz(R: np.ndarray) -> tuple[float, float, float, float]:
    x, y, z, w = fr.quaternion_xyzw(R)
    return (w, x, y, z)


def _rgb(c) -> tuple[int, int, int]:
    return tuple(round(255 * v) for v in c)  # type: ignore[return-value]


def _add_shape(server: Any, name: str, shape, opacity: float | None = None) -> None:
    T = shape.T
    pose = {"wxyz": _wxyz(T[:3, :3]), "position": tuple(T[:3, 3])}
    if shape.kind == "box":
        server.scene.add_box(name, _rgb(shape.color), tuple(shape.size), opacity=opacity, **pose)
    elif shape.kind == "cylinder":
        r, h = shape.size
        server.scene.add_cylinder(name, r, h, _rgb(shape.color), opacity=opacity, **pose)
    else:
        server.scene.add_icosphere(name, shape.size[0], _rgb(shape.color), **pose)


def _path_segments(xy: np.ndarray, z: float = 0.02) -> np.ndarray:
    pts = np.column_stack([xy, np.full(len(xy), z)])
    return np.stack([pts[:-1], pts[1:]], axis=1)


def populate(server: Any, scene: Scene, replay: Replay) -> Callable[[int], None]:
    """Add the scene to ``server``; return ``show(k)`` that poses everything at sample ``k``."""
    _, yourdfpy, ViserUrdf = _imports()
    server.scene.add_grid("/grid", width=14.0, height=14.0, position=(*replay.base[0, :2], 0.0))
    for i, s in enumerate(world_shapes(scene)):
        _add_shape(server, f"/world/shape_{i}", s, opacity=0.6)
    hinge = fr.hinge_transform(scene)
    server.scene.add_frame(
        "/door_hinge",
        show_axes=False,
        wxyz=_wxyz(hinge.rotation),
        position=tuple(hinge.translation),
    )
    panel = server.scene.add_frame("/door_hinge/panel", show_axes=False)
    for i, s in enumerate(door_shapes(scene)):
        _add_shape(server, f"/door_hinge/panel/shape_{i}", s)
    plan_xy = replay.plan_path[:, 1:3]
    server.scene.add_line_segments(
        "/paths/planned", _path_segments(plan_xy), PLAN_COLOUR, thickness=0.02
    )
    executed = server.scene.add_line_segments(
        "/paths/executed", _path_segments(replay.base[:2, :2]), EXEC_COLOUR, thickness=0.03
    )
    base = server.scene.add_frame("/robot", show_axes=False)
    urdf = yourdfpy.URDF.load(io.StringIO(robot_urdf_with_geometry()))
    robot = ViserUrdf(server, urdf, root_node_name="/robot")
    label = server.scene.add_label("/robot/status", "", position=(0.0, 0.0, 1.9))
    closed = scene.door.closed_angle

    def show(k: int) -> None:
        x, y, th = (float(v) for v in replay.base[k])
        base.position = (x, y, 0.0)
        base.wxyz = (math.cos(th / 2), 0.0, 0.0, math.sin(th / 2))
        robot.update_cfg(np.asarray(replay.arm[k]))
        door = float(replay.door[k]) - closed
        panel.wxyz = (math.cos(door / 2), 0.0, 0.0, math.sin(door / 2))
        if k >= 1:
            executed.points = _path_segments(replay.base[: k + 1, :2])
        state = "gripper on the handle" if replay.grasped[k] else "free"
        label.text = f"t = {replay.t[k]:.1f} s, door {math.degrees(door):+.0f} deg, {state}"

    show(0)
    return show


def schedule_markdown(replay: Replay) -> str:
    lines = ["**Contact schedule**", ""]
    for group, items in replay.contacts.items():
        for c in items:
            what = c.get("kind", "contact")
            extra = f" ({c['robot']} / {c['environment']})" if "robot" in c else ""
            lines.append(f"- {group} {what}: {c['start_s']:.2f} - {c['end_s']:.2f} s{extra}")
    return "\n".join(lines) if len(lines) > 2 else "**Contact schedule**: none"


def serve(scene: Scene, replay: Replay, port: int = 8080, duration_s: float | None = None) -> None:
    """Run the viewer at http://localhost:``port`` until Ctrl-C (or for ``duration_s`` [s])."""
    viser, _, _ = _imports()
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    show = populate(server, scene, replay)
    n = len(replay.t)
    slider = server.gui.add_slider("t [s]", 0.0, float(replay.t[-1]), 0.05, 0.0)
    play = server.gui.add_button("play / pause")
    server.gui.add_markdown(schedule_markdown(replay))
    state = {"playing": False}

    @slider.on_update
    def _(_event) -> None:
        show(replay.index_at(float(slider.value)))

    @play.on_click
    def _(_event) -> None:
        state["playing"] = not state["playing"]

    print(f"doorway view: http://localhost:{server.get_port()} ({n} samples; Ctrl-C to stop)")
    start = time.monotonic()
    try:
        while duration_s is None or time.monotonic() - start < duration_s:
            time.sleep(0.05)
            if state["playing"]:
                t = float(slider.value) + 0.05
                slider.value = t if t <= replay.t[-1] else 0.0
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
