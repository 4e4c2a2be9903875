"""Fuzz: seeded mutants of scene and plan files keep the CLI's contract (see tests/fuzzing.py):
exit 0 with a verified plan, or exit 1/2 with one line of message; no traceback; within
CASE_BOUND_S. benchmarks/fuzz.py runs thousands of cases."""

from __future__ import annotations

import json
from collections import Counter

import numpy as np
import pytest

from doorway.plan import save_plan
from fuzzing import CASE_BOUND_S, base_scene, check_case, mutate

CASES = 300  # per run of the suite (scene and plan files together)


@pytest.fixture(scope="module")
def bases(solved, examples_dir, tmp_path_factory):
    _, plan = solved("push-left")
    folder = tmp_path_factory.mktemp("fuzz")
    save_plan(plan, folder / "plan.json")
    scene_file = examples_dir / "push-left.toml"
    plan_dict = json.loads((folder / "plan.json").read_text())
    return folder, scene_file, base_scene(scene_file), plan_dict


def test_mutated_scene_and_plan_files_keep_the_cli_contract(bases):
    folder, scene_file, scene, plan = bases
    rng = np.random.default_rng(14)
    problems, exits = [], Counter()
    for i in range(CASES):
        kind = "scene" if i % 2 == 0 else "plan"
        case = mutate(kind, scene if kind == "scene" else plan, rng, quick=True)
        rc, found = check_case(case, folder, scene_file)
        exits[(kind, rc)] += 1
        problems += [f"case {i} ({kind}): {p}" for p in found]
    assert not problems, "\n".join(problems[:20])
    print(f"fuzz: {CASES} cases, exits {sorted(exits.items())}, bound {CASE_BOUND_S:g} s")
    # the mutants reach every outcome: refused files, planned ones, failed ones
    for outcome in (("scene", 0), ("scene", 2), ("plan", 0), ("plan", 2)):
        assert exits[outcome] >= 5, exits
