"""Execute the example plans with the Husky + UR10 in MuJoCo: success, errors, real-time factor.

    .venv/bin/python benchmarks/simulation.py [--tracker auto] [-o FILE.md]

Headless, no video. Every scene is planned once and executed with its own robot (the scene's
``[robot]`` outline and arm mount, as ``doorway simulate`` builds it). docs/simulation.md quotes
the table.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine_summary, write_report

from doorway import load_scene, plan
from doorway.benchmark import robot_kind
from doorway.cli import example_scenes
from doorway.scene import parse_scene
from doorway.simulation import SimSettings, simulate

HUSKY = sorted((example_scenes()[0].parent / "husky").glob("*.toml"))


def husky_915_scenes() -> list:
    """The husky-ur10 preset pushing through a standard 0.915 m (36 in) door, both hinge sides."""
    out = []
    sides = (("husky-push-915-left", -0.4575, 90.0, -90.0),  # hinge at -y, as push-left's
             ("husky-push-915-right", 0.4575, -90.0, 90.0))  # fmt: skip
    for name, hinge_y, closed, opened in sides:
        data = {
            "name": name,
            "robot": {"preset": "husky-ur10"},
            "door": {"hinge": [0.0, hinge_y], "closed_angle_deg": closed,
                     "open_angle_deg": opened, "width": 0.915, "handle_distance": 0.84},
            "start": {"pose": [-2.4, 0.0, 0.0]},
            "goal": {"pose": [2.4, 0.0, 0.0]},
            "planner": {"duration": 24.0, "steps": 120},
        }  # fmt: skip
        out.append(parse_scene(data, source=name))
    return out


def first_contact(m: dict) -> str:
    if not m["collision_events"]:
        return "-"
    e = m["collision_events"][0]
    return f"{e['robot']} / {e['environment']} at {e['t_s']:.1f} s"


def _robot_label(scene) -> str:
    r = scene.robot
    kind = robot_kind(scene)
    if kind == "disc":
        return f"disc {r.radius:g} m"
    return kind


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tracker", default="auto", choices=["auto", "mpc", "feedforward"])
    ap.add_argument("--control-rate", type=float, default=25.0)
    ap.add_argument("-o", "--output", type=Path, default=Path("benchmarks/simulation.md"))
    ap.add_argument("scenes", nargs="*", type=Path, help="more scene files (e.g. preset robots)")
    args = ap.parse_args()
    rows = []
    load_before = os.getloadavg()[0]
    scenes = [load_scene(p) for p in HUSKY + example_scenes() + list(args.scenes)]
    for scene in husky_915_scenes() + scenes:
        t0 = time.perf_counter()
        p = plan(scene)
        plan_s = time.perf_counter() - t0
        if p.status != "solved":
            rows.append((scene.name, "-", "plan failed", *["-"] * 11))
            continue
        for shape in (_robot_label(scene),):
            settings = SimSettings(control_rate_hz=args.control_rate, tracker=args.tracker)
            m = simulate(scene, p, settings).metrics
            row = (
                scene.name,
                shape,
                "yes" if m["success"] else "no",
                f"{m['final_door_angle_deg']:.1f}",
                f"{m['goal_error_m']:.3f}",
                f"{m['max_base_error_m']:.3f}",
                f"{m['max_ee_error_m']:.4f}",
                m["collisions"],
                m["regrasps"],
                m["solver_failures"],
                f"{m['real_time_factor']:.1f}",
                f"{m['ik_time_ms_mean']:.2f} / {m['ik_time_ms_p95']:.2f}",
                f"{m['tracker']} {m['tracker_time_ms_mean']:.2f}",
                first_contact(m),
            )
            rows.append(row)
            print(f"({plan_s:.1f} s plan) " + " | ".join(map(str, row)), flush=True)
    head = (
        "scene",
        "robot",
        "success",
        "door opened [deg]",
        "goal error [m]",
        "max base error [m]",
        "max grip-handle [m]",
        "collisions",
        "regrasps",
        "solver failures",
        "real-time factor",
        "IK step mean / p95 [ms]",
        "tracker step mean [ms]",
        "first forbidden contact",
    )
    about = (
        f"Machine: {machine_summary()}."
        f" Command: `python benchmarks/simulation.py --tracker {args.tracker} --control-rate "
        f"{args.control_rate:g}`. Headless, no video; real-time factor = simulated time / wall "
        "time of the whole loop (physics, tracker, IK, logging). 1-minute load average "
        f"{load_before:.1f} before and {os.getloadavg()[0]:.1f} after the runs (other jobs on "
        "the machine lower the real-time factors)."
    )
    write_report(args.output, "Simulation of the example plans", about, head, rows)


if __name__ == "__main__":
    main()
