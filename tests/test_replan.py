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
    # the replan's contact covers the executor's (its reach and arm rows hold while the
    # supervisor holds the handle), the door moves only inside the executor's
    (nc,) = new.contacts
    assert nc.t_start <= max(c.t_start, t) + 1e-9 and nc.t_end >= c.t_end - 1e-9
    moving = np.abs(np.diff(new.theta_door)) > 1e-6
    assert np.all(new.t[:-1][moving] >= c.t_start - 1e-9)
    assert np.all(new.t[1:][moving] <= c.t_end + 1e-9)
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
    # given the plan and the door: due only when the base or the door is off the plan
    on, door = _measured(p, 3.0)
    ref = Reference(p)
    assert not rp.due(3.0, on, ref, door)
    assert rp.due(3.0, (on[0] + 0.04, on[1], on[2]), ref, door)  # 4 cm off (threshold 3 cm)
    assert rp.due(3.0, on, ref, door + 0.06)  # the door 0.06 rad off (0.05)


def test_what_cannot_be_replanned_says_why(husky_push):
    scene, p = husky_push
    assert replannable(scene, p) == ""
    two = replace(p, contacts=(p.contacts[0], p.contacts[0]))
    assert "switch" in replannable(scene, two)
    timed = replace(scene, planner=replace(scene.planner, objective="time"))
    assert "objective" in replannable(timed, p)
    with pytest.raises(ValueError, match="cannot be replanned"):
        Replanner(scene, two)


# ---- in the closed loop --------------------------------------------------------------------


def test_a_tracker_follows_the_plan_it_is_given():
    from doorway.feedforward_tracker import FeedforwardTracker

    scene = load_scene(EXAMPLES / "husky" / "husky-push.toml")
    p = plan(scene)
    moved = replace(p, y=p.y + 0.5)
    tracker = FeedforwardTracker(p)
    pose = (float(p.x[5]), float(p.y[5]), float(p.theta_base[5]))
    before, _ = tracker.step(float(p.t[5]), pose)
    tracker.set_plan(moved)
    after, _ = tracker.step(float(p.t[5]), pose)
    assert tracker.plan is moved and before != after  # steers towards the new plan


@pytest.mark.parametrize("tracker", ["mpc", "feedforward"])
def test_husky_push_replanned_in_the_loop_succeeds_on_verified_replans(husky_push, tracker):
    from doorway.simulation import SimSettings, simulate

    scene, p = husky_push
    every = ReplanSettings(base_error=0.0, door_error=0.0)  # at every period, errors or not
    m = simulate(scene, p, SimSettings(replan=True, tracker=tracker, replanning=every)).metrics
    assert m["tracker"] == tracker
    assert m["success"] and m["collisions"] == 0
    assert m["replan"] == "on" and m["replans"] > 20
    assert m["replans_rejected"] <= m["replans"] // 2
    assert m["replan_solve_ms_p50"] > 0 and len(m["replan_rejections"]) <= 10
    off = simulate(scene, p, SimSettings(replan=False)).metrics
    assert off["replan"] == "off" and off["replans"] == 0
    # by default a re-solve is due only off the plan: nominal, the base tracks within 3 cm
    default = simulate(scene, p, SimSettings(replan=True)).metrics
    assert default["success"] and default["replans"] < m["replans"] // 4


@pytest.mark.slow
def test_replanning_gets_a_husky_past_a_hinge_3_cm_off_that_the_open_loop_hits():
    """Scene 13 of bench --simulate --seed 0 under hinge=0.03,0.035 (a Husky pulling): open
    loop the base touches the panel at 18.7 s; replanned from the measured door it passes.
    (Scene 5, this test's until the compliant hold of 2026-12-22, now passes open loop too.)
    Since the late grasp's wait (SimSettings.grasp_wait, 2026-12-24) the open loop passes here
    as well, so both runs are of the executor without it (grasp_wait = 0). They cap the
    re-solve at 12 Fatrop iterations, the default until 2026-12-25: at 9 (the default since)
    this run's replanned base also touches the panel, 7 mm deep at 17.2 s, though 700 runs
    side by side lost none to the cap (docs/simulation.md "The re-solve's cap")."""
    from doorway.benchmark import FamilySettings, fault_columns, generate_scenes
    from doorway.simulation import SimSettings, simulate

    scene = generate_scenes(14, 0, FamilySettings(arm_reach=True))[13]
    assert scene.robot.preset == "husky-ur10" and scene.door_type == "pull"
    faults, _ = fault_columns(scene.name, "hinge=0.03,0.035", 0)
    p = plan(scene)
    off = simulate(scene, p, SimSettings(faults=faults, replan=False, grasp_wait=0.0)).metrics
    assert not off["success"] and off["collision_events"][0]["environment"] == "door_panel"
    cap12 = ReplanSettings(max_iterations=12)
    on = simulate(
        scene, p, SimSettings(faults=faults, replan=True, grasp_wait=0.0, replanning=cap12)
    ).metrics
    assert on["success"], on["collision_events"][:2]
    waited = simulate(scene, p, SimSettings(faults=faults, replan=False)).metrics
    assert waited["success"] and waited["paused_s"] > 0, waited["collision_events"][:2]


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="a known loss of the re-solve's cap of 9 (2026-12-25)")
def test_the_hinge_contrast_at_the_default_cap():
    """The run above at the default cap of 9 Fatrop iterations: its replanned base touches the
    panel (7 mm deep at 17.2 s), the one run measured that the cap costs (outside the
    defaults: without the late grasp's wait). Strict: when a change gets it through, this
    test says so and the cap-12 pin above can go."""
    from doorway.benchmark import FamilySettings, fault_columns, generate_scenes
    from doorway.simulation import SimSettings, simulate

    scene = generate_scenes(14, 0, FamilySettings(arm_reach=True))[13]
    faults, _ = fault_columns(scene.name, "hinge=0.03,0.035", 0)
    m = simulate(scene, plan(scene), SimSettings(faults=faults, grasp_wait=0.0)).metrics
    assert m["success"], m["collision_events"][:1]
