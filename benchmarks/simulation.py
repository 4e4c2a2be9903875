"""Execute the example plans with the Husky + UR10 in MuJoCo: success, errors, real-time factor.

    .venv/bin/python benchmarks/simulation.py [--tracker auto] [-o FILE.md]

Headless, no video. Every scene is planned once; each plan runs on the Husky's real footprint
(box 990 x 670 mm) and, for the example scenes sized for a 0.30 m disc, also on the planner's
disc (``--base-shape disc``), so the table separates execution from the footprint mismatch.
docs/simulation.md quotes the table.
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
from doorway.cli import example_scenes
from doorway.simulation import SimSettings, simulate
from doorway.world import WorldSettings

HUSKY = sorted((example_scenes()[0].parent / "husky").glob("*.toml"))


def first_contact(m: dict) -> str:
    if not m["collision_events"]:
        return "-"
    e = m["collision_events"][0]
    return f"{e['robot']} / {e['environment']} at {e['t_s']:.1f} s"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tracker", default="auto", choices=["auto", "mpc", "feedforward"])
    ap.add_argument("--control-rate", type=float, default=25.0)
    ap.add_argument("-o", "--output", type=Path, default=Path("benchmarks/simulation.md"))
    args = ap.parse_args()
    rows = []
    load_before = os.getloadavg()[0]
    for path in HUSKY + example_scenes():
        scene = load_scene(path)
        t0 = time.perf_counter()
        p = plan(scene)
        plan_s = time.perf_counter() - t0
        if p.status != "solved":
            rows.append((scene.name, "-", "plan failed", *["-"] * 11))
            continue
        shapes = ("husky",) if path in HUSKY else ("husky", "disc")
        for shape in shapes:
            settings = SimSettings(
                control_rate_hz=args.control_rate,
                tracker=args.tracker,
                world=WorldSettings(base_shape=shape),
            )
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
        "base shape",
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
