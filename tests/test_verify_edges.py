"""Edge cases of the verifier and of scene validation, each pinning an exact value so that a
small bug in the check (a dropped radius, a shortened panel, a missing wall) is caught."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from doorway.planning import solvers
from doorway.planning.formulation import ROBUST
from doorway.planning.guess import three_phase_guess
from doorway.planning.terms.base import MOVING
from doorway.planning.transcription import build_nlp
from doorway.scene import Door, Obstacle, _distance_to_swing, load_scene
from doorway.verify import verify
from test_verify import Segment, build_plan, good_plan, push_left, straight_plan, with_states


def parked(scene, x, y, door_rate=0.0, heading=0.0, seconds=1.0):
    """A plan that stays at (x, y) for ``seconds`` (the door optionally moving)."""
    start = (x, y, heading, scene.door.closed_angle)
    return build_plan(scene, [Segment(seconds, 5, door_rate=door_rate)], start=start)


# ---- clearance: each kind of obstacle at a known distance ------------------------------------


def test_obstacle_clearance_counts_both_radii():
    scene = replace(push_left(), obstacles=(Obstacle((-1.0, 0.45), 0.2),))
    report = verify(scene, parked(scene, -1.0, 0.0))
    assert report.metrics["min_clearance_obstacle_m"] == pytest.approx(0.45 - 0.3 - 0.2)
    assert not report.check("clearance").ok


def test_a_wall_is_a_slab_with_square_corners_at_the_jamb():
    """The far wall of push_left is the box x in [-0.05, 0.05], y in [0.5, 5.5] (0.1 m thick):
    a 0.3 m disc at (-0.25, 0.3) is 0.283 m from its corner (-0.05, 0.5), so it touches; the
    same wall as a line (thickness 0) leaves it 0.02 m."""
    scene = push_left()
    assert scene.wall_thickness == pytest.approx(0.1)
    slab = verify(scene, parked(scene, -0.25, 0.3)).metrics["min_clearance_wall_m"]
    assert slab == pytest.approx(math.hypot(0.2, 0.2) - 0.3, abs=1e-9)
    thin = replace(scene, wall_thickness=0.0)
    line = verify(thin, parked(thin, -0.25, 0.3)).metrics["min_clearance_wall_m"]
    assert line == pytest.approx(math.hypot(0.25, 0.2) - 0.3, abs=1e-9)


def test_panel_clearance_uses_the_whole_panel_not_just_the_handle():
    scene = push_left()  # closed panel from (0, -0.5) to (0, 0.5), handle at y = 0.35
    report = verify(scene, parked(scene, -0.2, 0.45))
    # to the panel's face (half its thickness off the mid-plane)
    assert report.metrics["min_clearance_door_m"] == pytest.approx(
        0.2 - 0.3 - 0.5 * scene.door.thickness
    )


def test_hinge_side_wall_is_checked():
    scene = push_left()  # hinge-side wall from (0, -5.5) up to the hinge at (0, -0.5)
    report = verify(scene, parked(scene, -0.2, -1.5))
    assert report.metrics["min_clearance_wall_m"] == pytest.approx(
        0.2 - 0.3 - 0.5 * scene.wall_thickness
    )


def test_far_wall_is_checked():
    scene = push_left()  # far wall from (0, 0.5) up to (0, 5.5)
    report = verify(scene, parked(scene, -0.2, 1.5))
    assert report.metrics["min_clearance_wall_m"] == pytest.approx(
        0.2 - 0.3 - 0.5 * scene.wall_thickness
    )
    assert "wall" in report.check("clearance").detail


# ---- reach --------------------------------------------------------------------------------------


def test_door_moved_with_the_base_too_close_to_the_handle_fails_reach():
    scene = push_left()  # handle at (0, 0.35), r_min = 0.35
    report = verify(scene, parked(scene, -0.2, 0.35, door_rate=-0.05))
    reach = report.check("reach")
    assert not reach.ok
    assert reach.worst == pytest.approx(0.35 - 0.2, abs=0.01)


def test_door_moved_while_driving_out_of_reach_fails_at_the_end_of_the_interval():
    scene = push_left()
    start = (-0.6, 0.35, 0.0, scene.door.closed_angle)  # 0.6 m from the handle
    plan = build_plan(scene, [Segment(1.0, 1, v=-0.5, door_rate=-0.01)], start=start)
    reach = verify(scene, plan).check("reach")
    assert not reach.ok  # the end knot is 1.1 m from the handle
    assert reach.worst == pytest.approx(1.1 - 0.9, abs=0.01)


def test_door_knots_moving_without_a_door_rate_still_need_reach():
    scene = push_left()
    plan = parked(scene, -1.5, 0.0)  # 1.5 m from the handle, omega_door = 0 in the controls
    moved = with_states(plan, theta_door=plan.theta_door - 0.01 * np.arange(len(plan.t)))
    reach = verify(scene, moved).check("reach")
    assert not reach.ok and reach.worst > 0.5  # judged as a moving door, not only as creep


def test_reach_is_checked_between_knots():
    # one long interval: the base loops away from the handle and back while the door moves
    scene = push_left()
    start = (-0.8, 0.35, math.pi / 2, scene.door.closed_angle)
    plan = build_plan(
        scene, [Segment(2 * math.pi, 1, v=0.4, omega=1.0, door_rate=-0.01)], start=start
    )
    reach = verify(scene, plan).check("reach")
    assert not reach.ok and reach.worst > 0.5


def test_slow_creep_out_of_reach_is_caught_even_when_the_door_also_moves_normally():
    scene = push_left()
    near = (-0.6, 0.35, 0.0, scene.door.closed_angle)
    plan = build_plan(
        scene, [Segment(1.0, 10, door_rate=-0.1), Segment(10.0, 20000, v=-0.3)], start=near
    )
    k = np.arange(len(plan.t))
    creep = np.where(k > 10, -0.9e-6 * (k - 10), 0.0)  # below the moving threshold per step
    report = verify(scene, with_states(plan, theta_door=plan.theta_door + creep))
    reach = report.check("reach")
    assert not reach.ok and "out of reach" in reach.detail


def test_panel_sweep_uses_the_whole_panel():
    # a small disc 0.93 m from the hinge on the 45 deg line: beyond the handle (0.85 m), inside
    # the panel (1.0 m); the scene is built without validation, which would refuse it
    scene = push_left()
    c = (0.93 * math.cos(math.pi / 4), -0.5 + 0.93 * math.sin(math.pi / 4))
    blocked = replace(scene, obstacles=(Obstacle(c, 0.03),))
    check = verify(blocked, good_plan(scene)).check("panel_sweep")
    assert not check.ok and check.worst == pytest.approx(-0.03, abs=0.01)


# ---- rates and door range ---------------------------------------------------------------------


def test_heading_changing_faster_than_the_turn_limit_fails_turn_rate():
    scene = push_left()
    plan = build_plan(scene, [Segment(0.5, 1000)])  # omega_base = 0 in the controls
    turned = with_states(plan, theta_base=plan.theta_base + 0.9e-3 * np.arange(1001))
    assert not verify(scene, turned).check("turn_rate").ok  # 1.8 rad/s from the knots


@pytest.mark.parametrize("excess", [+0.1, -0.1])
def test_door_angle_outside_either_end_of_the_swing_fails_door_range(excess):
    scene = push_left()  # closed 90 deg, open 0 deg
    plan = parked(scene, -1.5, 0.0)
    edge = scene.door.closed_angle if excess > 0 else scene.door.open_angle
    moved = with_states(plan, theta_door=np.full(len(plan.t), edge + excess))
    check = verify(scene, moved).check("door_range")
    assert not check.ok and check.worst == pytest.approx(0.1)


# ---- crossing the wall --------------------------------------------------------------------------


def test_crossing_the_wall_line_beside_the_hinge_fails_doorway():
    scene = replace(push_left(), bounds=None)
    below = replace(scene, start=replace(scene.start, y=-3.0), goal=replace(scene.goal, y=-3.0))
    check = verify(below, straight_plan(below)).check("doorway")
    assert not check.ok
    assert check.worst == pytest.approx(2.5)  # 2.5 m beyond the hinge along the wall


def test_oblique_crossing_is_located_exactly():
    scene = replace(push_left(), bounds=None)
    start = (-1.0, 7.0, math.pi / 4, scene.door.closed_angle)
    plan = build_plan(scene, [Segment(10.0, 100, v=0.3)], start=start)
    check = verify(scene, plan).check("doorway")
    # crosses x = 0 at y = 8, i.e. 8.5 m from the hinge along the wall, 7.5 m past the jamb
    assert check.worst == pytest.approx(7.5, abs=1e-9)


def test_a_sample_exactly_on_the_wall_line_does_not_hide_a_crossing():
    door = replace(push_left().door, closed_angle=0.0, hinge=(-0.5, 0.0))  # wall along y = 0
    scene = replace(push_left(), door=door, bounds=None)
    start = (7.0, -2.0, math.pi / 2, door.closed_angle)
    plan = build_plan(scene, [Segment(16.0, 32, v=0.25)], start=start)  # a knot at y = 0
    assert np.any(np.isclose(plan.y, 0.0, atol=1e-12))
    assert not verify(scene, plan).check("doorway").ok
    assert verify(push_left(), good_plan(push_left())).check("doorway").ok


# ---- scene validation: the door's swept region -------------------------------------------------


@settings(max_examples=150, deadline=None)
@given(
    closed=st.floats(-4 * math.pi, 4 * math.pi),
    swing=st.floats(0.1, math.pi) | st.floats(-math.pi, -0.1),
    px=st.floats(-2.0, 2.0),
    py=st.floats(-2.0, 2.0),
)
def test_distance_to_swing_matches_brute_force(closed, swing, px, py):
    door = Door(hinge=(0.1, -0.2), closed_angle=closed, swing=swing, width=1.0, handle_distance=0.8)
    angles = closed + np.linspace(0.0, 1.0, 721) * swing
    s = np.linspace(0.0, 1.0, 201)
    pts = (
        np.array(door.hinge)
        + s[None, :, None] * np.stack([np.cos(angles), np.sin(angles)], -1)[:, None, :]
    )
    brute = float(np.min(np.linalg.norm(pts - np.array([px, py]), axis=-1)))
    # brute force samples every 0.25 deg and 5 mm: it over-estimates by at most ~6 mm
    d = _distance_to_swing(door, (px, py))
    assert d <= brute + 1e-9
    assert brute - d <= 6e-3


def test_obstacle_just_outside_the_swing_is_accepted(examples_dir):
    # push-left sweeps the quarter disc x >= 0, y >= -0.5 of radius 1 about (0, -0.5)
    base = load_scene(examples_dir / "push-left.toml")
    assert _distance_to_swing(base.door, (0.5, -0.62)) == pytest.approx(0.12)
    assert _distance_to_swing(base.door, (0.0, 0.62)) == pytest.approx(0.12)  # beyond closed
    assert _distance_to_swing(base.door, (0.9, 0.4)) == pytest.approx(math.hypot(0.9, 0.9) - 1)


# ---- the NLP's phase structure ------------------------------------------------------------------


@pytest.mark.parametrize("name", ["push-left", "pull-left"])
def test_door_rate_is_free_only_in_the_manipulation_phase(examples_dir, name):
    scene = load_scene(examples_dir / f"{name}.toml")
    guess = three_phase_guess(scene)
    nlp = build_nlp(scene, guess, ROBUST)
    _, n_man, _ = guess.phases
    pieces = guess.pieces  # the phases, a pull's exit split at the end of its release
    np.testing.assert_array_equal(nlp.phase_of_step, np.repeat(np.arange(len(pieces)), pieces))
    np.testing.assert_array_equal(nlp.door_moving, np.repeat([False, True, False], guess.phases))
    tp = nlp.template
    # bounds are constants of the structure; the phases live in the per-stage parameters
    stage = tp.params.slots["stage"]
    per_knot = nlp.p[stage[0] : stage[0] + stage[1]].reshape(nlp.n_steps + 1, -1)
    np.testing.assert_array_equal(per_knot[:-1, MOVING], nlp.door_moving)
    reach_on = per_knot[:, MOVING + 1] > 0
    assert reach_on.sum() == n_man + 1  # every manipulation knot, both ends included
    np.testing.assert_array_equal(np.flatnonzero(reach_on), nlp.reach_knots)
    assert all(nlp.g_names[r] == "reach" for r in tp.reach_rows)
    # a held door's rate enters only the cost: the solution's door rate is exactly 0 there
    result = solvers.solve_nlp(nlp, "ipopt", 300, warm=True)
    _, states, _ = nlp.unpack(result.w)
    assert result.found
    assert np.max(np.abs(result.w[tp.door_rate_cols[~nlp.door_moving]])) < 1e-6  # cost only
    k0, k1 = guess.phases[0], guess.phases[0] + guess.phases[1]
    assert np.ptp(states[: k0 + 1, 3]) < 1e-9  # closed until the grasp
    assert np.ptp(states[k1:, 3]) < 1e-9  # held open after the release
