"""A door with a closer: the planner holds a push door until the base has left the panel's
sweep, refuses a pull door, the verifier fails a plan that lets such a door go early or between
contacts, and the closed loop gets through with the door shutting behind it."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from doorway import plan
from doorway.exceptions import PlanningError
from doorway.faults import Faults
from doorway.planning.guess import closer_release, three_phase_guess
from doorway.scene import load_scene
from doorway.verify import check_closer, check_reach, verify

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
HUSKY_PUSH = EXAMPLES / "husky" / "husky-push.toml"
HUSKY_PULL = EXAMPLES / "husky" / "husky-pull.toml"


def _with_closer(scene):
    return Faults(closer_time=5.0).planned_scene(scene)


@pytest.fixture(scope="module")
def push_plans():
    """(scene with a closer, its plan, the plan of the same door without the closer)."""
    plain = load_scene(HUSKY_PUSH)
    scene = _with_closer(plain)
    return scene, plan(scene), plan(plain)


def test_a_push_door_with_a_closer_is_held_until_the_base_has_left_the_sweep(push_plans):
    scene, held, plain = push_plans
    assert scene.door.closer_stiffness > 0
    assert held.status == "solved", held.message
    closer = next(c for c in verify(scene, held).checks if c.name == "closer")
    assert closer.ok and closer.worst >= 0.0
    # the same door planned without its closer lets go as soon as it is open: with the base
    # in the closing panel's way, which the verifier names
    assert plain.status == "solved"
    check, _ = check_closer(scene, plain)
    assert not check.ok and "keep a contact" in check.detail
    assert held.contacts[-1].t_end > plain.contacts[-1].t_end + 2.0
    # the grasp is one, from the door's first motion on, on the start-side handle
    (grasp,) = held.contacts
    assert (grasp.mode, grasp.face) == ("grasp", "start_side")
    assert grasp.distance == pytest.approx(scene.door.handle_distance)


def test_a_pull_door_with_a_closer_is_refused_with_the_reason():
    scene = _with_closer(load_scene(HUSKY_PULL))
    p = plan(scene)
    assert p.status == "failed"
    assert "closer_stiffness" in p.message and "pull door" in p.message


def test_the_guess_keeps_the_grasp_to_the_first_knot_past_the_sweep():
    scene = _with_closer(load_scene(HUSKY_PUSH))
    g = three_phase_guess(scene)
    n_app, n_man, _ = g.phases
    (c,) = g.contacts
    assert c.first == n_app and c.last > n_app + n_man
    # the knot before the release is still in the sweep, the release's and all later are not
    assert closer_release(scene, g.states, c.last) == c.last
    assert closer_release(scene, g.states, c.last - 1) == c.last
    # a goal in the sweep: the base never leaves it, which the guess says
    near = replace(scene, goal=replace(scene.goal, x=0.6, y=0.0))
    with pytest.raises(PlanningError, match="closer"):
        closer_release(near, np.vstack([g.states[:-1], [0.6, 0.0, 0.0, g.states[-1, 3]]]),
                       n_app + n_man)  # fmt: skip


def test_a_door_with_a_closer_let_go_between_two_contacts_fails_the_verifier(push_plans):
    scene, held, _ = push_plans
    (c,) = held.contacts
    mid = 0.5 * (c.t_start + c.t_end)
    two = replace(held, contacts=(replace(c, t_end=mid - 0.5), replace(c, t_start=mid)))
    check, _ = check_closer(scene, two)
    assert not check.ok and "taken again" in check.detail
    assert check.time_s == pytest.approx(mid - 0.5)
    # without a closer the gap is the other rules' business, not this one's
    no_closer = replace(scene, door=replace(scene.door, closer_stiffness=0.0))
    assert check_closer(no_closer, two)[0].ok


def test_reach_is_checked_while_a_still_door_is_held(push_plans):
    """A grasp held past the door's last motion (a closer's) keeps the handle in reach: the
    plan that lets go as the door is open, with its grasp stretched to 21 s while the base
    drives on to the goal, fails the reach check (before, reach was checked only while the door
    moved)."""
    scene, held, plain = push_plans
    (c,) = plain.contacts
    stretched = replace(plain, contacts=(replace(c, t_end=held.contacts[0].t_end),))
    assert check_reach(scene, plain)[0].ok
    check, _ = check_reach(scene, stretched)
    assert not check.ok and check.time_s > c.t_end and "while it is held" in check.detail
    assert check_reach(scene, held)[0].ok  # the planned hold keeps it in reach


def test_only_a_closer_fault_reaches_the_planners_scene():
    scene = load_scene(HUSKY_PUSH)
    others = Faults(noise_position=0.02, hinge_offset=0.03, handle_offset=0.02, damping_scale=3.0,
                    slip_force=60.0, delay=2, wheel_slip=0.1, seed=3)  # fmt: skip
    assert others.planned_scene(scene) is scene
    with_closer = replace(others, closer_time=5.0)
    planned, world = with_closer.planned_scene(scene), with_closer.world_scene(scene)
    # both have a closer (the world's spring sized to its own, scaled, friction)
    assert planned.door.closer_stiffness > 0 and world.door.closer_stiffness > 0
    assert planned.door.hinge == scene.door.hinge  # the hinge error stays the world's
    # only the closer's presence: the world made from the planner's scene is the same world
    assert planned.door.damping == scene.door.damping
    assert with_closer.world_scene(planned) == world


def test_a_husky_pushes_through_a_door_with_a_5_s_closer_that_shuts_behind_it(push_plans):
    from doorway.simulation import SimSettings, simulate

    scene, held, plain = push_plans
    faults = Faults(closer_time=5.0)
    m = simulate(scene, held, SimSettings(faults=faults)).metrics
    assert m["success"], m
    assert m["collisions"] == 0 and m["max_door_angle_deg"] > 85.0
    assert abs(m["final_door_angle_deg"]) < 45.0  # the closer has swung it back behind the robot
    # the plan that lets go as the door is open: the panel swings onto the base
    m = simulate(scene, plain, SimSettings(faults=faults)).metrics
    assert not m["success"]
    assert m["collision_events"][0]["environment"] == "door_panel"
    assert m["collision_events"][0]["robot"].startswith("base")


def test_the_hand_backs_off_a_released_panel_with_a_closer_before_it_swings_back():
    """Seed-0 scene-0185 of `bench --simulate` under a 5 s closer: let go at the open door with
    the base out of the sweep, the panel swings back at the hand. Backing off over the 1 s of a
    door without a closer, the gripper was still on the panel's path 0.7 s after the release;
    over ``closer_backoff_time`` (0.5 s) it is out of the way."""
    from doorway.benchmark import FamilySettings, generate_scenes
    from doorway.simulation import SimSettings, simulate

    scene = generate_scenes(186, 0, FamilySettings(arm_reach=True))[185]
    assert scene.name == "scene-0185" and scene.door.closer_stiffness == 0.0
    faults = Faults(closer_time=5.0)
    held = plan(faults.planned_scene(scene))
    m = simulate(scene, held, SimSettings(faults=faults)).metrics
    assert m["success"] and m["collisions"] == 0, m["collision_events"]
    m = simulate(scene, held, SimSettings(faults=faults, closer_backoff_time=1.0)).metrics
    assert not m["success"]
    first = m["collision_events"][0]
    assert (first["robot"], first["environment"]) == ("gripper_b1", "door_panel"), first
    assert m["release_time_s"] < first["t_s"] < m["release_time_s"] + 1.0
