"""The contact schedule: its record and JSON, the planner's schedule, the verifier's rules."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from doorway.contacts import Contact, single_grasp
from doorway.exceptions import PlanFileError
from doorway.plan import Plan
from doorway.planning.planner import plan as make_plan
from doorway.scene import load_scene
from doorway.verify import check_contact, verify
from test_verify import good_plan, push_left

EXAMPLES = Path(__file__).parents[1] / "src" / "doorway" / "examples"


def _window(plan: Plan) -> tuple[float, float]:
    moving = np.flatnonzero(np.abs(np.diff(plan.theta_door)) > 1e-6)
    return float(plan.t[moving[0]]), float(plan.t[moving[-1] + 1])


def test_contacts_round_trip_through_json_read_by_a_plain_reader(tmp_path):
    plan = good_plan(push_left())
    plan.contacts = single_grasp(_window(plan), push_left().door.handle_distance)
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(plan.to_json_dict()))
    raw = json.loads(path.read_text())  # a second reader: the file's own keys
    (c,) = raw["contacts"]
    assert c["mode"] == "grasp" and c["face"] == "start_side"
    assert math.isclose(c["t_end"] - c["t_start"], _window(plan)[1] - _window(plan)[0])
    back = Plan.from_json_dict(raw, "plan.json")
    assert back.contacts == plan.contacts


@pytest.mark.parametrize(
    ("change", "names"),
    [
        ({"face": "left"}, "contacts[0].face"),
        ({"mode": "weld"}, "contacts[0].mode"),
        ({"t_start": "soon"}, "contacts[0].t_start"),
        ({"distance": -0.1}, "contacts[0].distance"),
        ({"t_end": -1.0}, "t_end"),
        ({"grip": 1}, "unknown key 'grip'"),
    ],
)
def test_a_bad_contact_names_its_key(change, names):
    plan = good_plan(push_left())
    data = plan.to_json_dict()
    data["contacts"] = [{**Contact(1.0, 5.0, "grasp", "start_side", 0.8).to_dict(), **change}]
    with pytest.raises(PlanFileError, match=names.replace("[", r"\[").replace("]", r"\]")):
        Plan.from_json_dict(data, "plan.json")


def test_overlapping_contacts_are_refused():
    data = good_plan(push_left()).to_json_dict()
    a = Contact(1.0, 5.0, "grasp", "start_side", 0.8).to_dict()
    b = Contact(4.0, 6.0, "push", "goal_side", 0.5).to_dict()
    data["contacts"] = [a, b]
    with pytest.raises(PlanFileError, match=r"contacts\[1\] starts at 4 s"):
        Plan.from_json_dict(data, "plan.json")


def test_the_verifier_rejects_a_mount_behind_the_held_face():
    scene = push_left()
    plan = good_plan(scene)  # the base circles the hinge in front of the start-side face
    w = _window(plan)
    assert check_contact(scene, plan)[0].ok  # no schedule: the start-side grasp
    plan.contacts = (Contact(*w, "grasp", "start_side", scene.door.handle_distance),)
    check, metrics = check_contact(scene, plan)
    assert check.ok and metrics["min_contact_side_m"] > 0.0
    held_behind = replace(
        plan, contacts=(Contact(*w, "grasp", "goal_side", scene.door.handle_distance),)
    )
    check, _ = check_contact(scene, held_behind)
    assert not check.ok and "behind the goal-side face" in check.detail
    assert not verify(scene, held_behind).ok


def test_the_door_moves_only_during_a_contact():
    scene = push_left()
    plan = good_plan(scene)
    t0, t1 = _window(plan)
    short = replace(
        plan,
        contacts=(Contact(t0, 0.5 * (t0 + t1), "grasp", "start_side", scene.door.handle_distance),),
    )
    check, _ = check_contact(scene, short)
    assert not check.ok and "outside every contact" in check.detail


def test_a_push_only_pushes():
    scene = push_left()  # a push door: pushing the start-side face opens it
    plan = good_plan(scene)
    w = _window(plan)
    assert check_contact(scene, replace(plan, contacts=(Contact(*w, "push", "start_side", 0.8),)))[
        0
    ].ok
    # the same motion with the door swinging the other way: the face comes toward the pusher
    back = replace(
        plan,
        theta_door=2 * plan.theta_door[0] - plan.theta_door,
        controls={**plan.controls, "omega_door": -plan.controls["omega_door"]},
        contacts=(Contact(*w, "push", "start_side", 0.8),),
    )
    check, _ = check_contact(scene, back)
    assert not check.ok


def _mount_front(scene, plan) -> np.ndarray:
    """Signed distance of the arm mount in front of the start-side face at the knots where the
    door moves (the test's own geometry: hinge, panel direction, start side)."""
    hx, hy = scene.door.hinge
    mx, my = scene.robot.arm_mount
    c, s = np.cos(plan.theta_base), np.sin(plan.theta_base)
    px, py = plan.x + c * mx - s * my, plan.y + s * mx + c * my
    side = np.sign(
        (scene.start.x - hx) * -math.sin(scene.door.closed_angle)
        + (scene.start.y - hy) * math.cos(scene.door.closed_angle)
    )
    front = side * (-(px - hx) * np.sin(plan.theta_door) + (py - hy) * np.cos(plan.theta_door))
    moving = np.abs(np.diff(plan.theta_door)) > 1e-6
    knots = np.zeros(len(plan.t), dtype=bool)
    knots[:-1] |= moving
    knots[1:] |= moving
    return front[knots]


@pytest.mark.parametrize("name", ["pull-left", "pull-right", "husky/husky-pull"])
def test_pull_plans_hold_the_handle_from_the_front(name):
    # the bug: every pull plan opened the door with the base on the far side of the panel from
    # the face it held (the arm through the panel; 0.5-1 m behind it on bench --simulate)
    scene = load_scene(EXAMPLES / f"{name}.toml")
    plan = make_plan(scene)
    assert plan.status == "solved", plan.message
    assert _mount_front(scene, plan).min() >= 0.04  # the NLP keeps 5 cm at the knots
    (c,) = plan.contacts
    assert (c.mode, c.face) == ("grasp", "start_side")
    assert math.isclose(c.distance, scene.door.handle_distance)
    assert (c.t_start, c.t_end) == pytest.approx(_window(plan))


def test_simulate_executes_every_schedule_as_its_supervisor_reads_it():
    pytest.importorskip("mujoco")
    from doorway.simulation import _grasp_window

    plan = good_plan(push_left())
    w = _window(plan)
    assert _grasp_window(plan, w) == w  # no schedule: the door's motion
    plan.contacts = single_grasp((w[0] + 0.5, w[1]), 0.8)
    assert _grasp_window(plan, w) == (w[0] + 0.5, w[1])
    # a switch of handles is a schedule of grasps; a push (refused until 2026-12-22) is a
    # contact of the schedule too, with its point on the face
    plan.contacts = (Contact(w[0], 5.0, "grasp", "start_side", 0.8),
                     Contact(6.0, w[1], "grasp", "goal_side", 0.8))  # fmt: skip
    assert _grasp_window(plan, w) == [(w[0], 5.0, 1, "grasp", 0.8), (6.0, w[1], -1, "grasp", 0.8)]
    plan.contacts = (Contact(w[0], 5.0, "grasp", "start_side", 0.8),
                     Contact(6.0, w[1], "push", "goal_side", 0.4))  # fmt: skip
    assert _grasp_window(plan, w)[1] == (6.0, w[1], -1, "push", 0.4)


@pytest.mark.parametrize("name", ["pull-left", "pull-omni", "husky/husky-pull"])
def test_the_base_stands_still_while_the_arm_lets_go(name):
    # the bug: the base drove on at the door's last motion, and the arm, still at the handle,
    # was swept into the panel (it pushed husky-pull's door back from 90 to 55 deg)
    from doorway.planning.formulation import RELEASE_TIME

    scene = load_scene(EXAMPLES / f"{name}.toml")
    plan = make_plan(scene)
    assert plan.status == "solved", plan.message
    _, t_end = _window(plan)
    k = int(np.searchsorted(plan.t, t_end - 1e-9))
    speed = np.hypot(np.diff(plan.x), np.diff(plan.y)) / np.diff(plan.t)
    turn = np.abs(np.diff(plan.theta_base)) / np.diff(plan.t)
    assert plan.t[k] == pytest.approx(t_end)
    still = (speed < 1e-6) & (turn < 1e-6)
    moves = np.flatnonzero(~still[k:])
    assert moves.size, "the base never drives on"
    assert plan.t[k + moves[0]] - t_end >= RELEASE_TIME - 1e-9
    assert speed[k + moves[0] :].max() > 0.05  # and it drives on afterwards


def test_a_push_releases_while_the_base_drives_on():
    # standing in the doorway while the arm stowed, then turning, swept it into the jamb
    scene = load_scene(EXAMPLES / "push-left.toml")
    plan = make_plan(scene)
    _, t_end = _window(plan)
    k = int(np.searchsorted(plan.t, t_end - 1e-9))
    speed = np.hypot(np.diff(plan.x), np.diff(plan.y)) / np.diff(plan.t)
    assert speed[k : k + 3].min() > 0.05


def test_a_face_without_a_handle_is_never_grasped():
    scene = push_left()
    plan = good_plan(scene)
    w = _window(plan)
    far = replace(plan, contacts=(Contact(*w, "grasp", "goal_side", scene.door.handle_distance),))
    # with a handle on each face the far grasp fails on the side rule only (the mount is in
    # front of the start-side face); with none on the far face, on the handle rule first
    check, _ = check_contact(scene, far)
    assert not check.ok and "start side only" not in check.detail
    one = replace(scene, door=replace(scene.door, handles="start_side"))
    check, _ = check_contact(one, far)
    assert not check.ok and "start side only" in check.detail and "handles" in check.detail
    assert check.time_s == pytest.approx(w[0], abs=0.01)
    # the same door may be pushed on that face (the push then fails on its side rule only: this
    # mount is in front of the start-side face), and grasped on the one that has the handle
    pushed = replace(plan, contacts=(Contact(*w, "push", "goal_side", 0.8),))
    check, _ = check_contact(one, pushed)
    assert "start side only" not in check.detail and "behind the goal-side face" in check.detail
    start = replace(
        plan, contacts=(Contact(*w, "grasp", "start_side", scene.door.handle_distance),)
    )
    assert check_contact(one, start)[0].ok


def test_the_planner_grasps_the_start_side_handle_of_a_one_handle_door(tmp_path):
    path = tmp_path / "one-handle.toml"
    text = (EXAMPLES / "pull-left.toml").read_text()
    path.write_text(text.replace("[door]\n", '[door]\nhandles = "start_side"\n', 1))
    scene = load_scene(path)
    assert scene.door.handles == "start_side"
    plan = make_plan(scene)
    assert plan.status == "solved" and plan.contacts
    assert {(c.mode, c.face) for c in plan.contacts} == {("grasp", "start_side")}
    assert verify(scene, plan).ok


def test_the_contact_point_stays_within_reach_and_a_grasp_is_at_the_handle():
    scene = push_left()  # the synthetic plan circles the hinge 0.65 m out (reach 0.35-0.9 m)
    plan = good_plan(scene)
    w = _window(plan)
    narrow = replace(scene, robot=replace(scene.robot, reach=(0.45, 0.9)))
    # a push 0.3 m from the hinge: 0.439 m from the mount throughout, inside 0.35 m, not 0.45 m
    near = replace(plan, contacts=(Contact(*w, "push", "start_side", 0.3),))
    assert check_contact(scene, near)[0].ok
    check, metrics = check_contact(narrow, near)
    assert not check.ok and "outside reach [0.45, 0.9] m" in check.detail
    assert metrics["max_contact_reach_violation_m"] == pytest.approx(0.45 - 0.4394, abs=1e-3)
    far = replace(plan, contacts=(Contact(*w, "push", "start_side", 1.0),))  # 0.598 m away
    assert check_contact(narrow, far)[0].ok
    # a grasp is made at the handle, nowhere else on the panel
    off = replace(plan, contacts=(Contact(*w, "grasp", "start_side", 0.7),))
    check, _ = check_contact(scene, off)
    assert not check.ok and "the handle is 0.850 m from it" in check.detail
