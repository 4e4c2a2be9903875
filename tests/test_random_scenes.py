"""Any wall orientation and position, either hinge side, start on either side, either drive:
a handful of seeded random scenes must solve and verify."""

import math

import numpy as np
import pytest

from doorway import SceneError, parse_scene, plan


def random_scene(seed: int) -> dict:
    rng = np.random.default_rng(seed)
    radius = rng.uniform(0.25, 0.40)
    margin = 0.05
    width = max(rng.uniform(0.8, 1.3), 2 * (radius + margin) + 0.05)
    r_min = rng.uniform(0.30, 0.40)
    r_max = rng.uniform(max(0.80, r_min + 0.4), 1.30)
    phi = rng.uniform(-math.pi, math.pi)
    hinge = rng.uniform(-3.0, 3.0, 2)
    e = np.array([math.cos(phi), math.sin(phi)])
    n = np.array([-e[1], e[0]])
    side = rng.choice([-1, 1])
    middle = hinge + 0.5 * width * e
    start = middle + side * rng.uniform(1.2, 3.0) * n + rng.uniform(-1, 1) * e
    goal = middle - side * rng.uniform(1.2, 3.0) * n + rng.uniform(-1, 1) * e
    return {
        "name": f"random-{seed}",
        "robot": {
            "drive": str(rng.choice(["unicycle", "omni"])),
            "radius": radius,
            "safety_margin": margin,
            "reach": [r_min, r_max],
            "max_speed": 0.6,
            "max_turn_rate": 1.0,
            "max_door_rate": 0.6,
        },
        "door": {
            "hinge": hinge.tolist(),
            "closed_angle_deg": math.degrees(phi),
            "open_angle_deg": float(rng.choice([-90.0, 90.0])),
            "width": width,
            "handle_distance": rng.uniform(0.7, 0.95) * width,
        },
        "start": {"pose": [*start.tolist(), rng.uniform(-180, 180)]},
        "goal": {"pose": [*goal.tolist(), rng.uniform(-180, 180)]},
    }


def valid_seeds(count: int) -> list[int]:
    seeds, seed = [], 1000
    while len(seeds) < count:
        try:
            parse_scene(random_scene(seed))
            seeds.append(seed)
        except SceneError:
            pass  # e.g. a goal inside the open panel's margin: refused before solving, fine
        seed += 1
    return seeds


@pytest.mark.parametrize("seed", valid_seeds(8))
def test_random_scene_solves_and_verifies(seed):
    scene = parse_scene(random_scene(seed))
    result = plan(scene)
    assert result.status == "solved", f"{scene.door_type} {scene.robot.drive}: {result.message}"
    assert result.verification["ok"]
