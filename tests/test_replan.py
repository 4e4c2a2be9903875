"""Receding-horizon replanning (doorway.planning.replan): the rest of a plan re-solved from a
measured state on the plan's own compiled structure, verified from that state, kept inside the
executor's contact schedule; and in the closed loop."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from doorway import plan
from doorway.planning.replan import Replanner, ReplanSettings, replannable
from doorway.reference import Reference
from doorway.scene import load_scene
from doorway.verify import verify

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def husky_push():
    scene = load_scene(EXAMPLES / "husky" / "husky-push.toml")
    return scene, plan(scene)


@pytest.fixture(scope="module")
def pull_left():
    scene = load_scene(EXAMPLES / "pull-left.toml")
    return scene, plan(scene)


def _measured(p, t: float, dx=0.0, dy=0.0, dh=0.0, ddoor=0.0):
    r = Reference(p).at(t)
    return (r.x + dx, r.y + dy, r.theta + dh), r.door + ddoor


@pytest.mark.parametrize("fixture", ["husky_push", "pull_left"])
@pytest.mark.parametrize("where", ["approach", "contact"])
def test_a_replan_starts_at_the_measured_state_and_is_verified_from_it(fixture, where, request):
    scene, p = request.getfixturevalue(fixture)
    rp = Replanner(scene, p, ReplanSettings(max_iterations=60))
    c = p.contacts[0]
    t = 1.5 if where == "approach" else 0.5 * (c.t_start + c.t_end)
    sign = np.sign(scene.door.swing)
    ddoor = -0.03 * sign if c.t_start < t else 0.0  # the door 1.7 deg behind the plan
    pose, door = _measured(p, t, 0.02, -0.015, 0.02, ddoor)
    assert rp.due(t, pose)
    new = rp.solve(t, p, pose, door)
    assert new is not None, rp.log[-1]
    assert rp.log[-1].accepted and rp.log[-1].reason == ""
    # on the same clock: from t to the plan's end, from the measured state
    assert new.t[0] == pytest.approx(t) and new.t[-1] == pytest.approx(p.t[-1])
    assert (new.x[0], new.y[0]) == pytest.approx(pose[:2], abs=1e-6)
    assert new.theta_door[0] == pytest.approx(door, abs=1e-6)
    # the door moves only inside the executor's contact, which the replan's contact lies in
    (nc,) = new.contacts
    assert c.t_start - 1e-9 <= nc.t_start and nc.t_end <= c.t_end + 1e-9
    moving = np.abs(np.diff(new.theta_door)) > 1e-6
    assert np.all(new.t[:-1][moving] >= nc.t_start - 1e-9)
    assert np.all(new.t[1:][moving] <= nc.t_end + 1e-9)
    # an independent check of the plan, moved back to its own clock
    back = replace(new, t=new.t - t, contacts=(replace(nc, t_start=nc.t_start - t,
                                                       t_end=nc.t_end - t),))  # fmt: skip
    start = replace(scene.start, x=pose[0], y=pose[1], heading=float(new.theta_base[0]))
    rest = replace(scene, start=start,
                   planner=replace(scene.planner, duration=float(p.t[-1] - t)))  # fmt: skip
    assert verify(rest, back, door_start=door).ok
    if abs(door - scene.door.closed_angle) > 1e-2:  # part-open: the plain check says so
        assert not verify(rest, back).ok


def test_a_replan_from_the_plans_own_state_keeps_the_plan(husky_push):
    scene, p = husky_push
    rp = Replanner(scene, p, ReplanSettings(max_iterations=60))
    t = 4.0
    pose, door = _measured(p, t)
    new = rp.solve(t, p, pose, door)
    assert new is not None
    ref = Reference(p)
    for tk in np.linspace(t, p.t[-1], 9):
        a, b = ref.at(float(tk)), Reference(new).at(float(tk))
        assert np.hypot(a.x - b.x, a.y - b.y) < 0.1
        assert abs(a.door - b.door) < 0.1


def test_replans_are_due_at_their_period_before_the_contacts_end_on_the_starts_side(husky_push):
    scene, p = husky_push
    rp = Replanner(scene, p, ReplanSettings(period=0.5))
    pose, door = _measured(p, 2.0)
    assert rp.due(2.0, pose)
    rp.solve(2.0, p, pose, door)
    assert not rp.due(2.3, _measured(p, 2.3)[0]) and rp.due(2.5, _measured(p, 2.5)[0])
    end = p.contacts[0].t_end
    assert not rp.due(end - 0.5, _measured(p, end - 0.5)[0])  # too little of the contact left
    past = (p.x[-1], p.y[-1], p.theta_base[-1])  # the goal is past the wall
    assert not rp.due(3.0, past)


def test_what_cannot_be_replanned_says_why(husky_push):
    scene, p = husky_push
    assert replannable(scene, p) == ""
    two = replace(p, contacts=(p.contacts[0], p.contacts[0]))
    assert "switch" in replannable(scene, two)
    timed = replace(scene, planner=replace(scene.planner, objective="time"))
    assert "objective" in replannable(timed, p)
    with pytest.raises(ValueError, match="cannot be replanned"):
        Replanner(scene, two)
