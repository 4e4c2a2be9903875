"""A robot that knows its command latency aims the tracker and the IK at where the commands
already on their way will have taken the base (SimSettings.latency, a Smith predictor)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from doorway.simulation import predict_base

DT = 0.04


@pytest.mark.parametrize("heading", [0.0, 1.2, -2.5])
def test_a_straight_command_moves_the_base_along_its_heading(heading):
    start = np.array([0.3, -1.0, heading])
    end = predict_base(start, [(0.5, 0.0, 0.0)] * 3, DT)
    step = np.array([0.06 * math.cos(heading), 0.06 * math.sin(heading), 0.0])
    assert end == pytest.approx(start + step)


def test_a_turning_command_follows_its_arc_and_lateral_motion_is_sideways():
    v, w, n = 0.4, 0.8, 10
    end = predict_base([0.0, 0.0, 0.0], [(v, 0.0, w)] * n, DT)
    t = n * DT  # the exact arc of radius v / w
    exact = [v / w * math.sin(w * t), v / w * (1 - math.cos(w * t)), w * t]
    assert end == pytest.approx(exact, abs=1e-12)
    side = predict_base([0.0, 0.0, math.pi / 2], [(0.0, 0.3, 0.0)], DT)
    assert side == pytest.approx([-0.012, 0.0, math.pi / 2], abs=1e-12)
    assert predict_base([1.0, 2.0, 3.0], [], DT) == pytest.approx([1.0, 2.0, 3.0])


def test_the_prediction_is_invariant_under_rigid_motions_of_the_plane():
    rng = np.random.default_rng(4)
    commands = [tuple(rng.uniform(-0.5, 0.5, 3)) for _ in range(4)]
    start = np.array([0.2, 0.1, 0.4])
    end = predict_base(start, commands, DT)
    a, shift = 0.9, np.array([1.5, -0.7])
    R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    moved = predict_base([*(R @ start[:2] + shift), start[2] + a], commands, DT)
    assert moved[:2] == pytest.approx(R @ end[:2] + shift)
    assert moved[2] == pytest.approx(end[2] + a)


@pytest.mark.slow
def test_a_known_latency_keeps_the_base_on_its_plan_under_a_delay():
    """husky-pull with every command two periods late: the tracker, fed the measured pose, lost
    the base (2.9 m off the plan, 2026-12-22); told the latency it stays within centimetres."""
    from doorway.cli import example_scenes
    from doorway.faults import Faults
    from doorway.planning.planner import plan
    from doorway.scene import load_scene
    from doorway.simulation import SimSettings, simulate

    scene = load_scene(example_scenes()[0].parent / "husky" / "husky-pull.toml")
    p = plan(scene)
    unknown = simulate(scene, p, SimSettings(faults=Faults(delay=2))).metrics
    known = simulate(scene, p, SimSettings(faults=Faults(delay=2), latency=2)).metrics
    assert unknown["max_base_error_m"] > 0.5
    assert known["max_base_error_m"] < 0.05
    assert known["latency_periods"] == 2


@pytest.mark.slow
def test_a_pull_released_while_the_door_turns_no_longer_hits_the_hand():
    """scene-0006 of bench --simulate (a pull), commands two periods late and the latency
    known: the hand let go as the plan said while the door still turned at 0.27 rad/s, and the
    door coasted into the opening gripper 0.16 s later. Holding on until the door has stopped
    (Supervisor._let_go) lets go at a still door, and nothing is touched."""
    from doorway.benchmark import FamilySettings, generate_scenes
    from doorway.faults import Faults
    from doorway.planning.planner import plan
    from doorway.simulation import SimSettings, simulate

    scene = generate_scenes(7, 0, FamilySettings(arm_reach=True))[6]
    assert scene.name == "scene-0006" and scene.door_type == "pull"
    p = plan(scene)
    assert p.status == "solved", p.message
    delayed = SimSettings(faults=Faults(delay=2), latency=2)
    m = simulate(scene, p, delayed).metrics
    assert m["collisions"] == 0, m["collision_events"]
    assert m["success"] is True, m
    # let go as the plan says (release_brake_max 0, before 2026-12-22): the gripper on the panel
    old = simulate(scene, p, replace(delayed, release_brake_max=0.0)).metrics
    assert old["collision_events"][0]["robot"].startswith("gripper"), old["collision_events"]
    assert old["success"] is False
