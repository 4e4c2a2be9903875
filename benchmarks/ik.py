"""Time one Pink IK step of the Husky + UR10 and what it is made of.

    .venv/bin/python benchmarks/ik.py [-n 2000] [-o FILE.md]

The arm follows a handle that moves along a circle (a door opening) from a base that stands
0.85 m in front of it; each configuration times ``ArmController.step`` with some of its parts
switched off, to show where the time goes against the issue's 0.3 ms.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine_summary, write_report

from doorway.arm_controller import ArmController
from doorway.cli import example_scenes
from doorway.scene import load_scene
from doorway.world import World

PUSH = example_scenes()[0].parent / "husky" / "husky-push.toml"


def time_steps(arm: ArmController, world: World, n: int) -> np.ndarray:
    scene = world.scene
    door0 = scene.door.closed_angle
    p, _ = world.handle_pose(door0)
    base = (p[0] - 0.85, p[1], 0.0)
    out = np.empty(n)
    for k in range(n):
        door = door0 + 0.5 * scene.door.swing * (0.5 - 0.5 * np.cos(2 * np.pi * k / n))
        arm.set_ee_target(*world.handle_pose(door))
        t0 = time.perf_counter()
        arm.step(base, door)
        out[k] = time.perf_counter() - t0
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=2000)
    ap.add_argument("-o", "--output", type=Path, default=Path("benchmarks/ik.md"))
    args = ap.parse_args()
    scene = load_scene(PUSH)
    world = World(scene)
    rows = []
    variants = {  # which barriers stay in the QP
        "full (as simulated)": ("self", "walls"),
        "no wall/panel barrier": ("self",),
        "no self-collision barrier": ("walls",),
        "no barriers": (),
    }
    for name, keep in variants.items():
        arm = ArmController(scene, 0.04)
        arm.barriers = [b for k, b in (("self", arm.self_collision), ("walls", arm.walls))
                        if k in keep]  # fmt: skip
        if "self" not in keep:  # no capsule distances in the configuration update either
            arm.configuration.collision_model = None
        time_steps(arm, world, 100)  # warm up
        dt = time_steps(arm, world, args.n) * 1e3
        rows.append(
            (name, f"{dt.mean():.3f}", f"{np.median(dt):.3f}", f"{np.percentile(dt, 95):.3f}")
        )
        print(" | ".join(rows[-1]), flush=True)
    head = ("IK step", "mean [ms]", "median [ms]", "p95 [ms]")
    about = (
        f"Machine: {machine_summary()}, "
        f"load average {os.getloadavg()[0]:.1f}. Command: `python benchmarks/ik.py -n {args.n}`."
        " One step = configuration update (kinematics, Jacobians, capsule distances), the"
        " QP's build (Pink's tasks, the barriers, the limits as bounds), DAQP's solve, the"
        " integration."
    )
    write_report(args.output, "Pink IK step time", about, head, rows)


if __name__ == "__main__":
    main()
