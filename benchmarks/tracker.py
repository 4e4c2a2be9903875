"""Time the base-tracking NMPC per backend in closed loop on an ideal kinematic base.

    .venv/bin/python benchmarks/tracker.py [--offset 0.3] [-o FILE.md]

For each example scene (planned first) and backend, the tracker drives a simulated base (exact
arcs at 100 Hz, inputs held between 20 Hz ticks) from the plan's start pose, and again from a
start offset by ``--offset`` metres sideways and radians in heading. Solve times are the solver
calls only; "step" is the whole ``BaseTracker.step`` (reference, warm start, solve).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from datetime import date
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import cpu_name

from doorway import load_scene, plan
from doorway.base_tracker import BaseTracker, TrackerSettings, kinematic_closed_loop

SCENES = ("push-left", "pull-left", "pull-omni")
BACKENDS = (  # (label, settings changes)
    ("fatrop", {"solver": "fatrop"}),
    ("ipopt", {"solver": "ipopt"}),
    ("rti", {"solver": "rti"}),
    ("rti + jit", {"solver": "rti", "jit": True}),
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--offset", type=float, default=0.3, help="[m and rad] second start offset")
    ap.add_argument("-o", "--output", type=Path, default=Path("benchmarks/tracker.md"))
    args = ap.parse_args()
    examples = Path(__file__).resolve().parents[1] / "examples"
    rows = []
    for name in SCENES:
        scene = load_scene(examples / f"{name}.toml")
        the_plan = plan(scene)
        if the_plan.status != "solved":
            raise SystemExit(f"{name}: the planner failed ({the_plan.message})")
        for label, changes in BACKENDS:
            settings = TrackerSettings.from_scene(scene, **changes)
            for offset in (0.0, args.offset):
                t0 = time.perf_counter()
                tracker = BaseTracker(the_plan, settings)
                build = time.perf_counter() - t0
                run = kinematic_closed_loop(tracker, (0.0, offset, offset))
                solve = run.solve_times_s * 1e3
                step = np.array([i.step_time_s for i in run.infos]) * 1e3
                iters = np.mean([i.iterations for i in run.infos])
                settled = run.error_m[run.t >= 10.0].max()
                row = (
                    name,
                    label,
                    f"{offset:.1f}",
                    f"{solve.mean():.3f}",
                    f"{np.percentile(solve, 95):.3f}",
                    f"{solve.max():.3f}",
                    f"{step.mean():.3f}",
                    f"{iters:.1f}",
                    str(run.failures),
                    f"{run.max_error_m * 100:.2f}",
                    f"{settled * 100:.2f}",
                    f"{run.final_error_m * 1000:.3f}",
                    f"{build:.2f}",
                )
                rows.append(row)
                print(" | ".join(row), flush=True)
    header = (
        "scene",
        "backend",
        "offset [m, rad]",
        "solve mean [ms]",
        "solve p95 [ms]",
        "solve max [ms]",
        "step mean [ms]",
        "iterations",
        "failures",
        "max error [cm]",
        "max error t>=10 s [cm]",
        "final error [mm]",
        "build [s]",
    )
    lines = [
        "# Base tracker timings",
        "",
        f"- date: {date.today().isoformat()}",
        f"- machine: {cpu_name()}, {os.cpu_count()} cores, {platform.system()} "
        f"{platform.release()}, Python {platform.python_version()}",
        "- command: `.venv/bin/python benchmarks/tracker.py"
        + (f" --offset {args.offset}" if args.offset != 0.3 else "")
        + "`",
        "- loop: ideal kinematic base, exact arcs at 100 Hz; tracker at 20 Hz, horizon 20 steps "
        "(1 s), default weights; offset = start displaced sideways [m] and turned [rad]",
        "- solve = the solver call(s) of one tick; step = all of `BaseTracker.step`; the machine "
        "was shared with other jobs, so maxima include scheduling noise",
        "- build = constructing the tracker; for `rti + jit` the first build of a problem compiles "
        "its C code (7-10 s), the second (offset run) loads it from the cache",
        "",
        "| " + " | ".join(header) + " |",
        "|" + "|".join("---" for _ in header) + "|",
        *("| " + " | ".join(r) + " |" for r in rows),
        "",
    ]
    args.output.write_text("\n".join(lines), encoding="utf-8")
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
