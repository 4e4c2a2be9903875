"""Still frames of simulated door traversals for the docs (like the paper's Figs. 5 and 6).

    MUJOCO_GL=egl .venv/bin/python benchmarks/frames.py [-o docs/images]

Plans and simulates the Husky-sized push and pull examples headless and renders, at a few
instants, an overview from above the start side and a close view of the gripper; writes one
montage PNG per scene.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

from doorway import load_scene, plan
from doorway.cli import example_scenes
from doorway.simulation import SimSettings, simulate

HUSKY = example_scenes()[0].parent / "husky"
TIMES = {  # [s] simulated times of the stills
    "husky-push": (4.0, 8.0, 12.0, 16.0, 20.0, 26.0),
    "husky-pull": (3.0, 5.5, 8.0, 10.0, 13.0, 20.0),
}


def render(name: str, times: tuple[float, ...], out: Path) -> Path:
    """Simulate scene ``name`` and write its montage of stills at ``times``."""
    import imageio.v2 as imageio
    import mujoco

    scene = load_scene(HUSKY / f"{name}.toml")
    p = plan(scene)
    door = scene.door
    centre = np.array(door.hinge) + 0.5 * door.width * np.array(door.direction(door.closed_angle))
    view = -np.array(door.normal) * scene.start_side
    azimuth = math.degrees(math.atan2(view[1], view[0]))
    sign = math.copysign(1.0, door.swing)
    shots: list[np.ndarray] = []
    state: dict = {"k": 0}

    def grab(t: float, world) -> None:
        k = state["k"]
        if k >= len(times) or t + 1e-9 < times[k]:
            return
        state["k"] += 1
        if "r" not in state:
            state["r"] = mujoco.Renderer(world.model, 360, 480)
        r = state["r"]
        overview = mujoco.MjvCamera()
        overview.lookat[:] = (*centre, 0.4)
        overview.distance, overview.azimuth, overview.elevation = 6.5, azimuth + 30, -62
        close = mujoco.MjvCamera()
        close.lookat[:] = world.grip_position()
        sight = world.grip_position()[:2] - world.base_pose()[:2]  # look over the robot's arm
        close.azimuth = math.degrees(math.atan2(sight[1], sight[0])) + 30
        close.distance, close.elevation = 1.5, -35
        tiles = []
        for cam in (overview, close):
            r.update_scene(world.data, cam)
            tiles.append(r.render().copy())
        opening = math.degrees((world.door_angle() - door.closed_angle) * sign)
        print(f"{name}: t = {t:.1f} s, door {opening:.0f} deg, grasped {world.grasped}")
        shots.append(np.concatenate(tiles, 0))

    result = simulate(scene, p, SimSettings(), callback=grab)
    print(f"{name}: success {result.success}")
    path = out / f"sim-{name}.png"
    imageio.imwrite(path, np.concatenate(shots, 1))
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", type=Path, default=Path("docs/images"))
    args = ap.parse_args()
    args.output.mkdir(parents=True, exist_ok=True)
    for name, times in TIMES.items():
        print(f"wrote {render(name, times, args.output)}")


if __name__ == "__main__":
    main()
