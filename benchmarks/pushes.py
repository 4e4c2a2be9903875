"""Planned pushes in physics: the pull scenes of `doorway bench --simulate --n 100 --seed S`
(the family with the UR10's reach) without a goal-side handle ([door] handles = "start_side")
and with [planner] contacts = "switch", so that every plan pulls the start-side handle
part-way and pushes the goal-side face on; planned and executed by `doorway bench --simulate`'s
own runner in worker processes.

    .venv/bin/python benchmarks/pushes.py [--seed S] [--n N] [--workers W] [-o DIR]

Writes DIR/results.csv (the columns of `bench --simulate`) and prints the counts and each
failed run's first forbidden contact. About 4 minutes on 2 cores for seed 0 (54 pulls).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from multiprocessing import get_context
from pathlib import Path

from doorway.benchmark import (
    SIM_COLUMNS,
    FamilySettings,
    generate_scenes,
    run_simulated,
    write_family_scene,
    write_rows,
)
from doorway.planning.planner import with_planner


def push_scenes(n: int, seed: int, folder: Path) -> list[str]:
    """The family's pull scenes, written without a goal-side handle and with the switch."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for scene in generate_scenes(n, seed, FamilySettings(arm_reach=True)):
        if scene.door_type != "pull":
            continue
        door = replace(scene.door, handles="start_side")
        scene = with_planner(replace(scene, door=door), contacts="switch")
        path = folder / f"{scene.name}.toml"
        write_family_scene(scene, path)
        paths.append(str(path))
    return paths


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100, help="family scenes (the pulls among them run)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("-o", "--output", type=Path, default=Path("doorway-pushes"))
    args = ap.parse_args()
    paths = push_scenes(args.n, args.seed, args.output / "scenes")
    with get_context("forkserver").Pool(args.workers) as pool:
        rows = sorted(pool.imap_unordered(run_simulated, paths), key=lambda r: r["scene"])
    write_rows(rows, args.output / "results.csv", SIM_COLUMNS)
    verified = sum(bool(r.get("verified")) for r in rows)
    success = sum(bool(r.get("success")) for r in rows)
    print(f"pulls {len(rows)}: verified {verified}, success {success}")
    for r in rows:
        if not r.get("success"):
            print(f"  {r['scene']}: {r.get('contacts')}, first contact {r.get('first_contact')}")


if __name__ == "__main__":
    main()
