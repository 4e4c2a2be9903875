"""Fuzz the CLI with thousands of seeded mutants of scene and plan files.

    .venv/bin/python benchmarks/fuzz.py [--cases 3000] [--seed 0] [-o benchmarks/fuzz.md]

Mutants of two example scenes (push-left, pull-omni) and of their solved plans, made by
``tests/fuzzing.py`` (the mutator ``make test`` runs 300 cases of): values replaced by
pathological ones (huge, tiny, negative, wrong types, 400-digit integers), keys dropped, files
truncated, garbage bytes, byte-order marks, 5001-digit numbers, deep nesting. Unlike the quick
mode of the test, the keys that decide the NLP's structure (steps, drive, ...) also take valid
new values, so some mutants compile a new structure. Each case runs ``doorway plan`` (scenes)
or ``doorway verify`` (plans) in this process and must keep the contract: exit 0 with a
verified plan, or exit 1/2 with one line of message; no traceback; at most CASE_BOUND_S.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections import Counter
from datetime import date
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import cpu_name

from doorway import load_scene, plan, save_plan
from fuzzing import CASE_BOUND_S, base_scene, check_case, mutate

ROOT = Path(__file__).resolve().parents[1]
SCENES = ("push-left", "pull-omni")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=3000, help="number of mutants (default 3000)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--budget", type=float, default=540.0, help="[s] stop after this wall time (default 540)"
    )
    ap.add_argument("-o", "--output", type=Path, help="write a Markdown report here")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    folder = Path(tempfile.mkdtemp(prefix="doorway-fuzz-"))
    bases = []
    for name in SCENES:
        path = ROOT / "examples" / f"{name}.toml"
        p = plan(load_scene(path))
        save_plan(p, folder / f"{name}.json")
        bases.append((path, base_scene(path), json.loads((folder / f"{name}.json").read_text())))
    exits: Counter = Counter()
    problems: list[str] = []
    slowest = (0.0, "")
    t0 = time.perf_counter()
    done = 0
    for i in range(args.cases):
        if time.perf_counter() - t0 > args.budget:
            break
        done += 1
        scene_file, scene, plan_dict = bases[i % len(bases)]
        kind = "scene" if (i // len(bases)) % 2 == 0 else "plan"
        case = mutate(kind, scene if kind == "scene" else plan_dict, rng, quick=False)
        tc = time.perf_counter()
        rc, found = check_case(case, folder, scene_file)
        seconds = time.perf_counter() - tc
        slowest = max(slowest, (seconds, f"{kind}: {case.what}"))
        exits[(kind, rc)] += 1
        problems += [f"case {i} ({kind}): {p}" for p in found]
        if (i + 1) % 250 == 0:
            print(f"{i + 1}/{args.cases} cases, {len(problems)} violations", file=sys.stderr)
    wall = time.perf_counter() - t0
    lines = [
        f"{done} of {args.cases} cases run (seed {args.seed}, budget {args.budget:g} s), "
        f"{len(problems)} contract violations, "
        f"wall time {wall:.0f} s; slowest case {slowest[0]:.1f} s ({slowest[1]}); "
        f"bound {CASE_BOUND_S:g} s per case",
        "",
        "| file | exit 0 | exit 1 | exit 2 |",
        "|---|---|---|---|",
    ]
    for kind in ("scene", "plan"):
        lines.append(f"| {kind} | " + " | ".join(str(exits[(kind, c)]) for c in (0, 1, 2)) + " |")
    lines += ["", *problems[:50]]
    report = "\n".join(lines) + "\n"
    print(report)
    if args.output:
        head = (
            f"# Fuzz run ({date.today()}, {cpu_name()}, "
            f"command: `.venv/bin/python benchmarks/fuzz.py --cases {args.cases} "
            f"--seed {args.seed}`)\n\n"
        )
        args.output.write_text(head + report, encoding="utf-8")
    sys.exit(1 if problems else 0)


if __name__ == "__main__":
    main()
