"""The cascade's last attempts: another start that is really another, and random restarts.

Both scenes are the two that `doorway bench --n 500 --seed 0` could not plan before
2026-12-22. scene-0230 (a rectangle base with its arm mounted 0.16 m to the left, pushing a
0.85 m door): its guess is the straight push of a long footprint whatever the seed, so the
fifth attempt (seed 1) started where the fourth had and was skipped as a repeat; without the
straight push, the arc search's guesses plan. scene-0061 (an omni rectangle pushing a 0.86 m
door held 0.80 m from the hinge): IPOPT reports local infeasibility from seeds 0 and 1; a
Fatrop restart from the thorough guess of seed 2 verifies.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from doorway import plan
from doorway.benchmark import generate_scenes
from doorway.planning import solvers
from doorway.planning.guess import _ArcScorer, three_phase_guess
from doorway.planning.planner import CASCADE, RESTART_SEEDS


@lru_cache(maxsize=1)
def family() -> dict:
    return {s.name: s for s in generate_scenes(231, 0)}


def test_the_cascade_ends_with_other_starts():
    fifth, *restarts = CASCADE[4:]
    assert fifth.guess_seed != CASCADE[3].guess_seed and not fifth.straight_push
    assert [a.guess_seed for a in restarts] == list(RESTART_SEEDS)
    assert all(a.guess_effort == 1.0 and not a.straight_push for a in restarts)


def test_without_the_straight_push_another_seed_is_another_guess():
    scene = family()["scene-0230"]
    straight = [three_phase_guess(scene, 1.0, seed).states for seed in (0, 1)]
    np.testing.assert_array_equal(*straight)  # the straight push does not depend on the seed
    arcs = [three_phase_guess(scene, 1.0, seed, straight_push=False).states for seed in (0, 1)]
    assert not np.array_equal(arcs[0], straight[0])
    assert not np.array_equal(arcs[0], arcs[1])


@pytest.mark.skipif("fatrop" not in solvers.BACKENDS, reason="casadi without Fatrop")
@pytest.mark.parametrize(
    "name, seed, backend", [("scene-0230", 1, "ipopt"), ("scene-0061", 2, "fatrop")]
)
def test_the_scenes_the_cascade_could_not_plan_now_verify(name, seed, backend):
    """scene-0230 by the fifth attempt (seed 1, no straight push, IPOPT), scene-0061 by the
    first restart (seed 2, Fatrop); the attempts before them still fail."""
    result = plan(family()[name])
    assert result.status == "solved", result.message
    attempts = result.solver["attempts"]
    last = attempts[-1]
    assert last["verified"] and not last["straight_push"]
    assert (last["guess_seed"], last["solver"]) == (seed, backend)
    assert not any(a.get("return_status") in ("Solve_Succeeded", "SOLVER_RET_SUCCESS")
                   and a["verified"] for a in attempts[:-1])  # fmt: skip


def test_a_restart_does_not_replace_the_main_attempts_failure(examples_dir):
    """When every attempt fails, the plan and message are the main attempts' (the restarts'
    starts are other guesses of the same scene, and their failure says less)."""
    from dataclasses import replace

    from doorway.planning.planner import _QUICK
    from doorway.scene import load_scene

    scene = load_scene(examples_dir / "push-left.toml")
    starved = replace(_QUICK, max_iterations=1)
    restart = replace(starved, max_iterations=2, guess_effort=1.0, guess_seed=2, restart=True,
                      straight_push=False)  # fmt: skip
    result = plan(scene, cascade=(starved, restart))
    assert result.status == "failed" and len(result.solver["attempts"]) == 2
    first, then = (a["iterations"] for a in result.solver["attempts"])
    assert first < then  # (Fatrop reports one iteration more than its cap)
    assert f"after {first} iterations" in result.message  # the first attempt's, not the restart's
    assert result.solver["iterations"] == first


def test_the_squared_segment_distances_give_the_same_margins():
    """The arc scorer keeps the segments' distances squared up to their minimum: the same
    numbers as the minimum of the distances (the square root is monotonic)."""
    from doorway.geometry import segment_distance_xy

    rng = np.random.default_rng(1)
    for scene in list(family().values())[:30]:
        theta = scene.door.closed_angle + np.linspace(0.0, 1.0, 24) * scene.door.swing
        scorer = _ArcScorer(scene, theta, scene.robot.clearance_radius, 0.05, None)
        hx, hy = scene.door.hinge
        x = hx + rng.uniform(-2.0, 2.0, (3, 20, 24))
        y = hy + rng.uniform(-2.0, 2.0, (3, 20, 24))
        want = np.full(x.shape, np.inf)
        for ax, ay, dx, dy in scorer.segments:
            want = np.minimum(want, segment_distance_xy(x, y, ax, ay, dx, dy) - scorer.infl)
        for cx, cy, r in scorer.discs:
            want = np.minimum(want, np.sqrt((x - cx) ** 2 + (y - cy) ** 2) - r)
        np.testing.assert_array_equal(scorer._clearance(x, y), want)
