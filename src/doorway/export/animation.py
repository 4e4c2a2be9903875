"""Animation: a top-down GIF of a plan (walls, door, base footprint, handle, arm line, contacts).

Drawn with matplotlib's object API on the Agg canvas (no display) and assembled with Pillow, both
core dependencies. The base is the planner's model of it: the disc of ``[robot] radius`` with a
heading tick; the arm is the line from the base centre to the handle while the plan grasps it.
A strip under the map shows the contact schedule and a cursor at the frame's time.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from ..exceptions import DoorwayError
from ..plan import Plan
from ..scene import Scene
from .replay import Replay, replay_from_plan

SIZE_IN = (6.4, 6.0)  # [in] figure size
DPI = 80


def _frame_times(replay: Replay, frames: int) -> np.ndarray:
    return np.linspace(float(replay.t[0]), float(replay.t[-1]), frames)


def _view(scene: Scene, replay: Replay) -> tuple[tuple[float, float], tuple[float, float]]:
    xs = np.concatenate([replay.base[:, 0], replay.plan_path[:, 1], [scene.door.hinge[0]]])
    ys = np.concatenate([replay.base[:, 1], replay.plan_path[:, 2], [scene.door.hinge[1]]])
    pad = scene.robot.radius + 0.4
    if scene.bounds is not None:
        (x0, x1), (y0, y1) = scene.bounds
        xs, ys = np.append(xs, [x0, x1]), np.append(ys, [y0, y1])
    return (xs.min() - pad, xs.max() + pad), (ys.min() - pad, ys.max() + pad)


def animate_plan(
    scene: Scene, plan: Plan, path: str | Path, frames: int = 60, fps: float = 10.0
) -> Path:
    """Write a GIF of ``plan`` with ``frames`` images at ``fps`` [1/s]; return its path."""
    if not 2 <= frames <= 2000:
        raise DoorwayError(f"animation frames {frames} must be between 2 and 2000")
    replay = replay_from_plan(plan, rate_hz=max(1.0, frames / max(plan.duration, 1e-3)))
    return animate_replay(scene, replay, path, frames, fps)


def animate_replay(
    scene: Scene, replay: Replay, path: str | Path, frames: int = 60, fps: float = 10.0
) -> Path:
    from PIL import Image

    fig = Figure(figsize=SIZE_IN, dpi=DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.12, 0.24, 0.85, 0.7))
    strip = fig.add_axes((0.12, 0.1, 0.85, 0.06))
    for a, b in scene.wall_segments:
        ax.plot([a[0], b[0]], [a[1], b[1]], color="0.15", lw=3, solid_capstyle="butt")
    for o in scene.obstacles:
        ax.add_patch(Circle(o.center, o.radius, color="0.55"))
    ax.plot(
        replay.plan_path[:, 1],
        replay.plan_path[:, 2],
        "--",
        color="#d95f02",
        lw=1,
        label="planned base path",
    )
    ax.plot(scene.goal.x, scene.goal.y, "k*", ms=10)
    (ax.set_xlim(*_view(scene, replay)[0]), ax.set_ylim(*_view(scene, replay)[1]))
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    door = scene.door
    (panel,) = ax.plot([], [], color="saddlebrown", lw=4, solid_capstyle="butt", label="door")
    (handle,) = ax.plot([], [], "o", color="#c2185b", ms=6, label="handle")
    (arm,) = ax.plot([], [], color="#1b9e77", lw=2.5, label="arm (grasping)")
    (heading,) = ax.plot([], [], color="k", lw=1.5)
    base = Circle((0, 0), scene.robot.radius, fc="#fdd9a0", ec="#d95f02", lw=1.5, label="base")
    ax.add_patch(base)
    title = ax.text(0.5, 1.02, "", transform=ax.transAxes, ha="center", fontsize=11)
    ax.legend(loc="upper right", fontsize=7)
    schedule = replay.contacts.get("planned", [])
    for c in schedule:
        strip.axvspan(c["start_s"], c["end_s"], color="#1b9e77", alpha=0.5)
    strip.set_xlim(float(replay.t[0]), float(replay.t[-1]))
    strip.set_yticks([])
    strip.set_xlabel("t [s]   (green: gripper on the handle)", fontsize=8)
    cursor = strip.axvline(0.0, color="k", lw=1.5)
    moving = (panel, handle, base, arm, heading, title, cursor)
    for artist in moving:  # drawn on a saved background (blitting): axes are drawn once
        artist.set_animated(True)
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    images = []
    for t in _frame_times(replay, frames):
        k = replay.index_at(float(t))
        x, y, th = replay.base[k]
        ang = float(replay.door[k])
        e, h = door.free_edge(ang), door.handle(ang)
        panel.set_data([door.hinge[0], e[0]], [door.hinge[1], e[1]])
        handle.set_data([h[0]], [h[1]])
        base.center = (x, y)
        r = scene.robot.radius
        heading.set_data([x, x + r * math.cos(th)], [y, y + r * math.sin(th)])
        arm.set_data(([x, h[0]], [y, h[1]]) if replay.grasped[k] else ([], []))
        cursor.set_xdata([t, t])
        opening = math.degrees(ang - door.closed_angle)
        title.set_text(f"{scene.name}: t = {t:5.1f} s, door {opening:+.0f} deg")
        fig.canvas.restore_region(background)
        for artist in moving:
            artist.axes.draw_artist(artist)
        rgba = np.asarray(fig.canvas.buffer_rgba())
        images.append(Image.fromarray(rgba[..., :3]).quantize(colors=64))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(
        path,
        save_all=True,
        append_images=images[1:],
        duration=round(1000 / fps),
        loop=0,
        optimize=True,
    )
    return path
