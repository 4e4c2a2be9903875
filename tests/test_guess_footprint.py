"""The three-phase guess for footprint robots: a continuous push, the arm mount's reach.

Both scenes are from `doorway bench --n 500 --seed 0` (numbers rounded), where the guess was the
cause of a failed plan: a Husky pushing a 0.856 m door, whose straight-push guess jumped 2 m
through the doorway at 80 degrees of opening, and a rectangle base with its arm mounted 0.32 m
off the centre, whose guess measured the reach from the centre.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from doorway import plan
from doorway.planning.guess import _continuous_picks, three_phase_guess
from doorway.scene import parse_scene

TIMING = {"duration": 25.0, "steps": 100}


def _scene(robot: dict, door: dict, start, goal, name: str, bounds=None):
    data = {
        "name": name,
        "robot": {
            "drive": "unicycle",
            "safety_margin": 0.04,
            "reach": [0.66, 1.17],
            "max_speed": 0.6,
            "max_turn_rate": 1.0,
            "max_door_rate": 0.6,
            "arm_radius": 0.06,
            **robot,
        },
        "door": {"handle_height": 0.95, "thickness": 0.04, **door},
        "wall": {"extent": 5.0, "thickness": 0.1},
        "start": {"pose": start},
        "goal": {"pose": goal},
        "planner": TIMING,
    }
    if bounds is not None:
        data["bounds"] = bounds
    return parse_scene(data)


def husky_narrow_push():
    return _scene(
        {"preset": "husky-ur10"},
        {
            "hinge": [3.5109, 3.1455],
            "closed_angle_deg": -9.9467,
            "open_angle_deg": 90.496,
            "width": 0.8559,
            "handle_distance": 0.6158,
        },
        [4.0854, 1.1929, 81.951],
        [5.0884, 4.6559, 23.018],
        "husky-narrow-push",
        bounds={"x": [1.1031, 7.4961], "y": [-1.2148, 7.0636]},
    )


def offset_mount_push():
    return _scene(
        {
            "footprint": [
                [0.4938, 0.2863],
                [-0.4938, 0.2863],
                [-0.4938, -0.2863],
                [0.4938, -0.2863],
            ],
            "arm_mount": [-0.2753, -0.1647],
        },
        {
            "hinge": [-4.4347, 1.7296],
            "closed_angle_deg": -200.33,
            "open_angle_deg": 87.31,
            "width": 0.8818,
            "handle_distance": 0.7130,
        },
        [-5.0705, 3.8560, -46.073],
        [-6.0309, -0.8716, -187.63],
        "offset-mount-push",
    )


def _mount_to_handle(scene, guess) -> np.ndarray:
    """Arm mount to handle distance at the guess's manipulation knots [m]."""
    states = _manipulation(scene, guess)
    c, s = np.cos(states[:, 2]), np.sin(states[:, 2])
    mx, my = scene.robot.arm_mount
    mount = states[:, :2] + np.column_stack([c * mx - s * my, s * mx + c * my])
    handle = np.array(scene.door.hinge) + scene.door.handle_distance * np.column_stack(
        [np.cos(states[:, 3]), np.sin(states[:, 3])]
    )
    return np.hypot(*(mount - handle).T)


def _manipulation(scene, guess):
    a, m, _ = guess.phases
    return guess.states[a : a + m + 1]


def test_continuous_picks_never_jump_farther_than_allowed():
    m = -np.ones((50, 3))
    m[10, 0], m[11, 1], m[45, 2] = 0.1, 0.1, 0.1  # the third angle's only place is 34 rows on
    assert _continuous_picks(m, max_rows=4) is None
    m[14, 2] = 0.05
    assert list(_continuous_picks(m, max_rows=4)) == [10, 11, 14]


def test_a_narrow_push_guess_moves_the_base_continuously_and_plans():
    scene = husky_narrow_push()
    guess = three_phase_guess(scene, 1 / 16, 0)
    states = _manipulation(scene, guess)
    step = np.hypot(*np.diff(states[:, :2], axis=0).T)
    dt = scene.planner.duration / scene.planner.steps
    # a knot the base could reach in one step (the old guess jumped 2 m at 80 degrees)
    assert step.max() <= 1.5 * scene.robot.max_speed * dt
    result = plan(scene)
    assert result.status == "solved", result.message


@pytest.mark.parametrize("make", [offset_mount_push, husky_narrow_push])
def test_the_guess_holds_the_handle_from_the_arm_mount(make):
    scene = make()
    guess = three_phase_guess(scene, 1 / 16, 0)
    reach, robot = _mount_to_handle(scene, guess), scene.robot
    tolerance = 0.02  # [m] the guess samples the arc coarser than the knots
    assert reach.min() >= robot.r_min - tolerance
    assert reach.max() <= robot.r_max + tolerance
    assert math.isfinite(float(_manipulation(scene, guess).sum()))


def test_the_offset_mount_push_plans():
    result = plan(offset_mount_push())
    assert result.status == "solved", result.message


def test_the_arc_scorer_scores_all_covering_discs_at_once_as_one_at_a_time():
    """The arc search's margins with every covering disc in one NumPy call (2026-12-17, the
    Husky's guess ~10 % faster) are those of one disc at a time (to rounding: NumPy's
    vectorised loops may differ in the last bit), either way along the path, on scenes of the
    benchmark family."""
    from doorway.benchmark import generate_scenes
    from doorway.planning.guess import _ArcScorer

    rng = np.random.default_rng(0)
    checked = 0
    for scene in generate_scenes(40, 0):
        theta = scene.door.closed_angle + np.linspace(0.0, 1.0, 24) * scene.door.swing
        scorer = _ArcScorer(scene, theta, scene.robot.clearance_radius, 0.05, None)
        if not scorer.offsets:
            continue
        hx, hy = scene.door.hinge
        x = hx + rng.uniform(-2.0, 2.0, (30, 24))
        y = hy + rng.uniform(-2.0, 2.0, (30, 24))
        for reverse in (False, True):
            psi = np.arctan2(np.gradient(y, axis=1), np.gradient(x, axis=1)) + math.pi * reverse
            c, s = np.cos(psi), np.sin(psi)

            def placed(o, c=c, s=s, x=x, y=y):
                return x + c * o[0] - s * o[1], y + s * o[0] + c * o[1]

            mx, my = (x, y) if scorer.mount is None else placed(scorer.mount)
            d = np.hypot(mx - scorer.handle[0], my - scorer.handle[1])
            one = np.minimum(d - scorer.reach[0], scorer.reach[1] - d)
            if scorer.centred:
                one = np.minimum(one, scorer._clearance(x, y))
            for o in scorer.offsets:
                one = np.minimum(one, scorer._clearance(*placed(o)))
            np.testing.assert_allclose(
                scorer.pointwise(x, y, None, reverse), one, rtol=0, atol=1e-12
            )
            checked += 1
    assert checked >= 10


def test_an_omni_base_with_its_arm_off_centre_falls_back_to_a_unicycle_guess():
    """`doorway bench --n 500 --seed 1` scene-0311: an omni rectangle with its arm mount 0.14 m
    off the centre pushing a 0.96 m door held 0.86 m from the hinge. The omni guess keeps the
    mount's offset inside the reach annulus both ways round (a 0.18 m band), found no arc and
    the scene failed; the unicycle's guess (the base along its path, the mount with that
    heading) holds the handle, and the omni plan from it verifies."""
    from doorway.benchmark import generate_scenes

    scene = generate_scenes(312, 1)[311]
    assert scene.robot.drive == "omni" and math.hypot(*scene.robot.arm_mount) > 0.1
    guess = three_phase_guess(scene, 1 / 16, 0)
    assert guess.controls.shape[1] == 4  # an omni base's controls (vx, vy, omega, door)
    reach, robot = _mount_to_handle(scene, guess), scene.robot
    assert reach.min() >= robot.r_min - 0.02 and reach.max() <= robot.r_max + 0.02
    result = plan(scene)
    assert result.status == "solved", result.message
