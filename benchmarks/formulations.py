"""Measure each formulation variant on the example scenes: converged? verified? time, iterations.

    .venv/bin/python benchmarks/formulations.py [--max-iterations 3000] [-o FILE.md]

Each row changes one thing relative to the paper-faithful NLP, so the table shows which departure
matters (docs/formulation.md quotes it).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import machine_summary, write_report

from doorway import load_scene, plan
from doorway.cli import example_scenes
from doorway.planning.formulation import ABLATIONS
from doorway.planning.planner import Attempt, with_planner

# one attempt per formulation (the thorough guess, IPOPT's default start), so the table compares
# formulations, not the planner's fallback cascade
SINGLE = (Attempt(guess_effort=1.0, guess_seed=0, warm=False, solver="ipopt"),)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-iterations", type=int, default=3000)
    ap.add_argument("-o", "--output", type=Path, default=Path("benchmarks/formulations.md"))
    ap.add_argument("--variants", default=",".join(ABLATIONS))
    args = ap.parse_args()
    rows = []
    for path in example_scenes():
        scene = with_planner(load_scene(path), max_iterations=args.max_iterations)
        for name in args.variants.split(","):
            t0 = time.perf_counter()
            result = plan(scene, formulation=ABLATIONS[name], cascade=SINGLE)
            wall = time.perf_counter() - t0
            v = result.verification or {}
            failed = [k for k, c in (v.get("checks") or {}).items() if not c["ok"]]
            row = (
                scene.name,
                name,
                result.solver.get("return_status", "?"),
                result.solver.get("iterations", 0),
                f"{wall:.2f}",
                "yes" if v.get("ok") else "no",
                ", ".join(failed) or "-",
                f"{v.get('max_reach_violation_m', float('nan')):.3f}",
                f"{v.get('min_clearance_m', float('nan')):+.3f}",
            )
            rows.append(row)
            print(" | ".join(map(str, row)), flush=True)
    head = (
        "scene",
        "formulation",
        "IPOPT status",
        "iterations",
        "time [s]",
        "verified",
        "failed checks",
        "max reach violation [m]",
        "min clearance [m]",
    )
    about = (
        f"Machine: {machine_summary()}."
        f" Command: `python benchmarks/formulations.py --max-iterations "
        f"{args.max_iterations}`."
    )
    write_report(args.output, "Formulation ablation", about, head, rows)


if __name__ == "__main__":
    main()
