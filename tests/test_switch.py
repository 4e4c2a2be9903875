"""The planned contact switch: a pull door opened by two contacts, planned in one NLP, checked by
the verifier's contact rules, and executed by the simulator as a schedule of grasps."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from doorway.contacts import Contact
from doorway.exceptions import SceneError
from doorway.planning.planner import plan as make_plan
from doorway.planning.planner import with_planner
from doorway.planning.switch_guess import switch_guess
from doorway.scene import load_scene
from doorway.verify import check_arm, check_contact, verify

CORRIDOR = Path(__file__).parents[1] / "src" / "doorway" / "examples" / "husky"
CORRIDOR = CORRIDOR / "husky-pull-corridor.toml"


@pytest.fixture(scope="module")
def corridor():
    """(scene, plan) of the Husky pulling a 0.915 m door from a 1.6 m corridor."""
    scene = load_scene(CORRIDOR)
    return scene, make_plan(scene)


def _front(scene, plan, contact: Contact) -> np.ndarray:
    """Arm mount in front of ``contact``'s face at the plan's knots within it [m]."""
    k = (plan.t >= contact.t_start - 1e-9) & (plan.t <= contact.t_end + 1e-9)
    th, door = plan.theta_base[k], plan.theta_door[k]
    mx, my = scene.robot.arm_mount
    m = np.column_stack([plan.x[k] + np.cos(th) * mx - np.sin(th) * my,
                         plan.y[k] + np.sin(th) * mx + np.cos(th) * my])  # fmt: skip
    sign = scene.start_side * contact.face_sign
    normal = sign * np.column_stack([-np.sin(door), np.cos(door)])
    return np.sum(normal * (m - np.array(scene.door.hinge)), axis=1)


def test_a_pull_from_a_corridor_switches_to_the_goal_side_handle(corridor):
    # the bug: with one grasp a Husky could not pull a 0.915 m door from a 1.6 m corridor (it
    # needs the pocket beside the open panel); the plan failed
    scene, plan = corridor
    assert plan.status == "solved", plan.message
    assert verify(scene, plan).ok
    first, second = plan.contacts
    assert (first.mode, first.face, second.mode, second.face) == (
        "grasp", "start_side", "grasp", "goal_side"
    )  # fmt: skip
    assert first.t_end < second.t_start
    # the door stands still between the contacts and ends open
    k = (plan.t > first.t_end + 1e-9) & (plan.t < second.t_start - 1e-9)
    assert np.ptp(plan.theta_door[k]) < 1e-9
    opened = abs(plan.theta_door[k][0] - scene.door.closed_angle) / abs(scene.door.swing)
    assert 0.3 < opened < 0.95
    assert plan.theta_door[-1] == pytest.approx(scene.door.open_angle, abs=1e-3)
    # each contact is held from the side its face looks at
    for c in plan.contacts:
        assert _front(scene, plan, c).min() >= 0.04

    attempts = plan.solver["attempts"]
    assert any(a.get("switch_fraction") for a in attempts)
    # with one grasp only, the same scene fails
    one = make_plan(with_planner(scene, contacts="grasp"))
    assert one.status == "failed"


def test_the_verifier_holds_each_contact_to_its_own_face(corridor):
    scene, plan = corridor
    first, second = plan.contacts
    assert check_arm(scene, plan)[0].ok
    # the second contact called a start-side grasp: the mount is behind that face
    wrong = replace(plan, contacts=(first, replace(second, face="start_side")))
    check, _ = check_contact(scene, wrong)
    assert not check.ok and "behind the start-side face" in check.detail
    assert check.time_s >= second.t_start - 0.05
    # and the arm model on that face lies along or through the panel
    assert not check_arm(scene, wrong)[0].ok


@pytest.fixture(scope="module")
def pushed(corridor):
    """(scene, plan) of the corridor's door without a goal-side handle: a switch to a push."""
    scene, _ = corridor
    one = replace(scene, door=replace(scene.door, handles="start_side"))
    return one, make_plan(with_planner(one, contacts="switch"))


def test_a_door_without_a_far_handle_is_pushed_on(pushed):
    one, plan = pushed
    assert plan.status == "solved", plan.message
    first, second = plan.contacts
    assert (first.mode, second.mode, second.face) == ("grasp", "push", "goal_side")
    report = verify(one, plan)
    assert report.ok
    # a push only pushes: the pushed face moves away from the mount
    k = np.searchsorted(plan.t, second.t_start + 1e-9)
    rate = plan.controls["omega_door"][k - 1 : np.searchsorted(plan.t, second.t_end - 1e-9)]
    assert np.all(one.start_side * second.face_sign * rate <= 1e-9)
    pulled = plan.controls["omega_door"].copy()
    toward = -0.1 * one.start_side * second.face_sign  # the pushed face toward the mount
    pulled[k - 1] = -pulled[k - 1] if abs(pulled[k - 1]) > 1e-3 else toward
    tampered = replace(plan, controls={**plan.controls, "omega_door": pulled})
    check, _ = check_contact(one, tampered)
    assert not check.ok and "a push contact pulls the door" in check.detail


def test_the_switching_times_and_the_push_point_are_decision_variables(pushed):
    # until 2026-12-22 every step of an effort plan was T / N, so each contact began and ended
    # on a knot of the guess's grid, and a push was always at the handle's distance
    from doorway.planning.formulation import (
        PUSH_EDGE_MARGIN,
        PUSH_NEAREST,
        REACH_TIME,
        RELEASE_TIME,
    )
    from doorway.verify import check_reach

    scene, plan = pushed
    first, second = plan.contacts
    T, step = scene.planner.duration, scene.planner.duration / scene.planner.steps
    events = np.array([first.t_start, first.t_end, second.t_start, second.t_end])
    assert np.abs(events / step - np.round(events / step)).max() > 0.05  # off the T / N grid
    assert plan.t[-1] == pytest.approx(T, abs=1e-6)  # the pieces share the fixed duration
    # each piece keeps the time the arm needs: to reach, to let go, to reach again from stowed
    assert first.t_start >= REACH_TIME - 1e-6
    assert second.t_start - first.t_end >= RELEASE_TIME + REACH_TIME - 1e-6
    still = (plan.t >= first.t_end - 1e-9) & (plan.t <= first.t_end + RELEASE_TIME - 1e-6)
    assert np.ptp(plan.x[still]) < 1e-6 and np.ptp(plan.y[still]) < 1e-6  # the release
    # the push's point is the NLP's: within its range on the panel's face, held near the
    # handle's distance by its cost (push_point)
    width = scene.door.width
    assert PUSH_NEAREST * width - 1e-6 <= second.distance <= width - PUSH_EDGE_MARGIN + 1e-6
    assert abs(second.distance - scene.door.handle_distance) < 0.01
    # the verifier measures the reach to the contact's own point (it measured to the handle)
    assert check_reach(scene, plan)[0].ok
    far = replace(plan, contacts=(first, replace(second, distance=0.1)))
    check, _ = check_reach(scene, far)
    assert not check.ok and second.t_start - 0.05 <= check.time_s <= second.t_end + 0.05


def test_a_switch_nlp_carries_the_pieces_steps_and_the_push_point(corridor):
    import casadi as ca

    from doorway.planning.formulation import ROBUST
    from doorway.planning.transcription import build_nlp

    scene, _ = corridor
    one = replace(scene, door=replace(scene.door, handles="start_side"))
    guess = switch_guess(one, 1.0, 0, 0.7, "push")
    assert guess.piece_kinds == ("approach", "contact", "release", "transit", "contact",
                                 "release", "exit")  # fmt: skip
    nlp = build_nlp(one, guess, ROBUST)
    tp, names = nlp.template, np.array(nlp.g_names)
    assert tp.tau_cols.size == 7 and tp.push_col == tp.tau_cols[-1] + 1
    row = names == "duration"  # the pieces share T exactly (objective = "effort")
    assert nlp.lbg[row] == nlp.ubg[row] == tp.n_steps
    g = np.asarray(ca.Function("g", [tp.w, tp.p], [tp.g])(nlp.w0, nlp.p)).ravel()
    assert g[row] == pytest.approx(tp.n_steps)  # the guess's steps: every tau 1
    # one least-time row per piece, met by the guess
    assert np.sum(names == "piece_times") == 7 and np.all(g[names == "piece_times"] >= -1e-9)
    # the push point starts at the handle's distance, where its cost is 0; elsewhere the cost
    # is weights.push_point per m^2 of the distance from the handle's
    assert nlp.push_distance(nlp.w0) == pytest.approx(one.door.handle_distance)
    f = ca.Function("f", [tp.w, tp.p], [tp.f])
    _, span = nlp.push_span
    w = nlp.w0.copy()
    w[tp.push_col] += 0.1 / span  # 10 cm further along the panel
    assert nlp.push_distance(w) == pytest.approx(one.door.handle_distance + 0.1)
    extra = float(f(w, nlp.p)) - float(f(nlp.w0, nlp.p))
    assert extra == pytest.approx(ROBUST.weights.push_point * 0.1**2, rel=1e-9)
    # a switch of two grasps has no push point
    held = build_nlp(scene, switch_guess(scene, 1.0, 0, 0.7), ROBUST)
    assert held.template.push_col == -1 and held.push_distance(held.w0) is None


@pytest.mark.parametrize("hinge", ["left", "right"])
def test_a_planned_push_is_executed_as_a_contact_on_the_plan_clock(hinge, tmp_path):
    """examples/husky/husky-pull-corridor-push.toml (no goal-side handle) and its mirror image:
    the planned push of the goal-side face is executed, not refused (exit 2 until 2026-12-22):
    one grasp closes (the start-side handle), the fingertips then push the door open the rest
    of the way without a grasp, the plan clock stops for nothing but a late first grasp, and
    nothing but the gripper touches
    the door (on the right, the coasting panel touched a backing fingertip 0.06 s after the
    push until the hand's release from a push was allowed to touch the face it pushed)."""
    pytest.importorskip("mujoco")
    pytest.importorskip("pink")
    from doorway.simulation import SimSettings, simulate

    path = CORRIDOR.with_name("husky-pull-corridor-push.toml")
    if hinge == "right":  # mirrored about the corridor's axis
        text = path.read_text()
        assert text.count("hinge = [0.0, -0.4575]") == 1 and text.count("_angle_deg = 90.0") == 2
        text = text.replace("hinge = [0.0, -0.4575]", "hinge = [0.0, 0.4575]")
        text = text.replace("_angle_deg = 90.0", "_angle_deg = -90.0")
        path = tmp_path / "right.toml"
        path.write_text(text)
    scene = load_scene(path)
    assert (scene.door.hinge[1] > 0) == (hinge == "right")
    plan = make_plan(with_planner(scene, contacts="switch"))  # the switch alone: 2.5 s
    assert plan.status == "solved", plan.message
    assert [c.mode for c in plan.contacts] == ["grasp", "push"]
    push = plan.contacts[1]
    result = simulate(scene, plan, SimSettings())
    m, series = result.metrics, result.series
    assert m["success"] is True, m
    # the clock stops only while the first grasp is late (the arm reaches from stowed in the
    # 3 s the plan gives it and closes 0.2 s after; since 2026-12-24 the plan waits for it)
    assert m["collisions"] == 0 and m["paused_s"] <= 0.3 and m["grasps"] == 1
    assert m["paused_s"] <= m["grasp_time_s"] - m["planned_door_window_s"][0] + 1e-9
    door = np.degrees(np.abs(series["door"] - scene.door.closed_angle))
    late = m["paused_s"]  # simulated time = plan time + the grasp's wait
    at = np.interp([push.t_start + late, push.t_end + late + 1.0], series["t"], door)
    assert at[1] - at[0] > 10.0  # the push opened it on (from about 70 to about 90 deg)
    grasped = series["grasped"][series["t"] > push.t_start + late - 1.0]
    assert np.all(grasped == 0.0)  # by contact
    ((t0, t1),) = m["push_windows_s"]  # the supervisor's push phase, on the plan's times
    assert t0 == pytest.approx(push.t_start + late, abs=0.1)
    assert t1 == pytest.approx(push.t_end + late, abs=0.1)
    assert m["pushes_missed"] == []  # the fingertips touched the face in the push


def test_a_run_whose_planned_push_never_touches_the_door_fails():
    """Let go while it still turns (release_brake_max 0: the release before 2026-12-22), the
    released door coasts to 73 deg, past the 72 deg (0.8 of the swing) that counts as open:
    without its push the run would pass for a success. With the push's target 0.3 m off the
    face the fingertips never touch it, and the run fails on the missed push."""
    pytest.importorskip("mujoco")
    pytest.importorskip("pink")
    from doorway.simulation import SimSettings, simulate

    scene = load_scene(CORRIDOR.with_name("husky-pull-corridor-push.toml"))
    plan = make_plan(with_planner(scene, contacts="switch"))
    m = simulate(scene, plan, SimSettings(push_depth=-0.3, release_brake_max=0.0)).metrics
    assert m["pushes_missed"] == [1] and m["success"] is False
    assert m["door_opened"] and m["collisions"] == 0  # nothing else would have failed it


def test_the_switch_guess_moves_with_the_scene(corridor):
    scene, _ = corridor
    # without the corridor (bounds do not rotate) the way round is longer: 30 s
    scene = with_planner(replace(scene, bounds=None), duration=30.0)
    guess = switch_guess(scene, 1 / 16, 0, 0.7)
    moved = scene.transformed(0.6, (1.0, -2.0))
    again = switch_guess(moved, 1 / 16, 0, 0.7)
    c, s = np.cos(0.6), np.sin(0.6)
    xy = guess.states[:, :2] @ np.array([[c, s], [-s, c]]) + np.array([1.0, -2.0])
    np.testing.assert_allclose(again.states[:, :2], xy, atol=1e-6)
    np.testing.assert_allclose(again.states[:, 2:], guess.states[:, 2:] + 0.6, atol=1e-6)
    assert again.contacts == guess.contacts
    first, second = guess.contacts
    assert first.last + first.release < second.first  # released, then round the edge


def test_an_unknown_contacts_setting_names_the_key(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(
        CORRIDOR.read_text().replace("steps = 50", 'steps = 50\ncontacts = "sometimes"')
    )
    with pytest.raises(SceneError, match="contacts") as exc:
        load_scene(path)
    assert "sometimes" in str(exc.value) and "switch" in str(exc.value)


def test_the_push_only_rows_hold_on_the_push_steps_only(corridor):
    import casadi as ca

    from doorway.planning.formulation import ROBUST
    from doorway.planning.transcription import build_nlp

    scene, _ = corridor
    one = replace(scene, door=replace(scene.door, handles="start_side"))
    guess = switch_guess(one, 1.0, 0, 0.7, "push")
    nlp = build_nlp(one, guess, ROBUST)
    tp, names = nlp.template, np.array(nlp.g_names)
    w = nlp.w0.copy()
    w[tp.door_rate_cols] = 0.5  # the door opening at half its rate limit on every step
    g = np.asarray(ca.Function("g", [tp.w, tp.p], [tp.g])(w, nlp.p)).ravel()
    rows = g[names == "push_only"]  # one per step
    pushed = guess.contacts[1]
    expected = np.zeros(tp.n_steps)
    expected[pushed.first : pushed.last] = 0.5 * -one.start_side  # the goal-side face's sign
    np.testing.assert_allclose(rows, expected, atol=1e-12)
    assert np.all(nlp.ubg[names == "push_only"] == 0.0)
    # a schedule of grasps has no such rows; both keep the reach at the midpoints too
    held = build_nlp(scene, switch_guess(scene, 1.0, 0, 0.7), ROBUST)
    assert "push_only" not in held.g_names
    assert "reach_mid" in held.g_names and "reach_mid" in nlp.g_names


@pytest.mark.parametrize("name", ["pull-left", "push-right"])
def test_a_one_grasp_schedule_gives_the_per_stage_parameters_of_before(name):
    # the schedule generalises the per-stage parameters; for one grasp they must stay what
    # they were (the one-hot phase, the door moving on the steps of the manipulation phase,
    # its knots, its interior, the release's held base) and the contact is the start-side
    # handle at every knot
    from doorway.planning.formulation import ROBUST
    from doorway.planning.guess import three_phase_guess
    from doorway.planning.terms.base import BASE_HELD, CONTACT, MOVING, N_PIECES
    from doorway.planning.transcription import build_nlp

    scene = load_scene(Path(__file__).parents[1] / "examples" / f"{name}.toml")
    guess = three_phase_guess(scene, 1 / 16)
    nlp = build_nlp(scene, guess, ROBUST)
    tp = nlp.template
    stage = nlp.p[tp.n_global_params :].reshape(tp.n_steps + 1, tp.n_stage_params)
    n, (k0, n_man, _) = tp.n_steps, guess.phases
    manip = np.zeros(n + 1, dtype=bool)
    manip[k0 : k0 + n_man + 1] = True
    moving = manip[:-1] & manip[1:]
    pieces = len(guess.pieces)
    phase = np.repeat(np.arange(pieces), guess.pieces)
    # one contact: its pieces are the three phases, the exit split at the end of a release
    n_exit = guess.phases[2] - guess.release
    assert guess.pieces == (*guess.phases[:2], *((guess.release,) if guess.release else ()), n_exit)
    np.testing.assert_array_equal(stage[:n, :pieces], np.eye(pieces)[phase])
    np.testing.assert_array_equal(stage[:, pieces:N_PIECES], 0.0)  # a switch's pieces
    np.testing.assert_array_equal(stage[:n, MOVING], moving)
    np.testing.assert_array_equal(stage[:, MOVING + 1], manip)
    np.testing.assert_array_equal(stage[1:n, MOVING + 2], moving[:-1] & moving[1:])
    held = np.zeros(n, dtype=bool)
    held[k0 + n_man : k0 + n_man + guess.release] = True
    np.testing.assert_array_equal(stage[:n, BASE_HELD], held)
    door = scene.door
    np.testing.assert_array_equal(
        stage[:, CONTACT:], np.tile([scene.start_side, door.handle_distance,
                                     door.handle_offset, 0.0, 0.0], (n + 1, 1))
    )  # fmt: skip
    assert tp.nx == 4 and tp.tau_cols.size == 0 and tp.push_col == -1  # the steps are T / N
    assert "push_only" not in nlp.g_names and "reach_mid" not in nlp.g_names


@pytest.mark.parametrize(
    ("example", "extra", "why"),
    [
        ("push-left", 'contacts = "switch"', "needs a pull door"),
        ("pull-left", 'contacts = "switch"\nformulation = "paper"', 'needs formulation = "robust"'),
    ],
)
def test_a_switch_where_none_can_be_planned_is_refused(tmp_path, example, extra, why):
    text = (Path(__file__).parents[1] / "examples" / f"{example}.toml").read_text()
    assert "[planner]\n" in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace("[planner]\n", f"[planner]\n{extra}\n", 1))
    with pytest.raises(SceneError, match="contacts") as exc:
        load_scene(path)
    assert why in str(exc.value) and "switch" in str(exc.value)
