"""Closed-loop properties of the planner: examples solve and verify, plans are invariant under
rigid motions of the scene, and the verifier catches corrupted plans."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from doorway import load_scene, plan, verify
from doorway.cli import main
from doorway.geometry import rotate
from doorway.plan import Plan, load_plan
from doorway.planning.planner import with_planner


@pytest.mark.parametrize(
    "name", ["push-left", "push-right", "pull-left", "pull-right", "pull-omni"]
)
def test_examples_solve_and_verify(solved, name):
    scene, result = solved(name)
    assert result.status == "solved", result.message
    assert result.verification["ok"]
    assert result.door_type == scene.door_type
    # the plan ends at the goal with the door open, and starts where the scene says
    assert math.hypot(result.x[-1] - scene.goal.x, result.y[-1] - scene.goal.y) <= 0.10
    assert abs(result.theta_door[-1] - scene.door.open_angle) < 1e-3
    assert result.x[0] == pytest.approx(scene.start.x)
    # a fresh verification of the returned plan agrees with the one stored in it
    assert verify(scene, result).ok


def test_mirrored_hinge_gives_mirrored_plan(solved):
    _, left = solved("push-left")
    _, right = solved("push-right")
    # push-right is push-left mirrored in y = 0
    np.testing.assert_allclose(right.x, left.x, atol=2e-3)
    np.testing.assert_allclose(right.y, -left.y, atol=2e-3)
    np.testing.assert_allclose(right.theta_base, -left.theta_base, atol=2e-3)


@pytest.mark.parametrize("name", ["push-left", "pull-left"])
def test_rigid_motion_of_scene_gives_the_moved_plan(examples_dir, name):
    scene = replace(load_scene(examples_dir / f"{name}.toml"), bounds=None)
    angle, shift = 2.1, (3.0, -7.5)
    moved = scene.transformed(angle, shift)
    a, b = plan(scene), plan(moved)
    assert a.status == b.status == "solved", (a.message, b.message)
    expected_xy = rotate(np.column_stack([a.x, a.y]), angle) + np.asarray(shift)
    # the guesses agree to 0.1 mm (test_guess); the two NLPs are solved to the first attempt's
    # tolerance (1e-4) along different rounding paths: 0.5 mm apart on pull-left at 50 knots
    np.testing.assert_allclose(np.column_stack([b.x, b.y]), expected_xy, atol=1e-3)
    np.testing.assert_allclose(b.theta_base, a.theta_base + angle, atol=1e-3)
    np.testing.assert_allclose(b.theta_door, a.theta_door + angle, atol=1e-3)
    np.testing.assert_allclose(b.t, a.t, atol=1e-6)


def _copy(p: Plan, **arrays) -> Plan:
    data = p.to_json_dict()
    data.update({k: list(map(float, v)) for k, v in arrays.items() if k != "controls"})
    if "controls" in arrays:
        data["controls"] = {k: list(map(float, v)) for k, v in arrays["controls"].items()}
    return Plan.from_json_dict(data)


def test_verifier_catches_plan_through_a_wall(solved):
    scene, good = solved("push-left")
    x, y = good.x.copy(), good.y.copy()
    hx, hy = scene.door.hinge
    k = len(x) // 2
    x[k], y[k] = hx - 0.1, hy - 0.4  # a knot inside the wall below the hinge
    report = verify(scene, _copy(good, x=x, y=y))
    assert not report.ok
    clearance = next(c for c in report.checks if c.name == "clearance")
    assert not clearance.ok and clearance.worst < -0.1
    assert "wall" in clearance.detail


def test_verifier_catches_door_moving_out_of_reach(solved):
    scene, good = solved("push-left")
    # move the door 20 knots earlier: it now swings while the base is still approaching
    shift = 20
    th = np.concatenate([good.theta_door[shift:], np.full(shift, good.theta_door[-1])])
    wd = np.diff(th) / good.dt  # controls consistent with the shifted door
    controls = dict(good.controls, omega_door=wd)
    report = verify(scene, _copy(good, theta_door=th, controls=controls))
    reach = next(c for c in report.checks if c.name == "reach")
    assert not reach.ok and reach.worst > 0.05
    assert not report.ok


def test_cli_plan_writes_verified_plan_and_figure(examples_dir, tmp_path, capsys):
    out, fig = tmp_path / "plan.json", tmp_path / "plan.png"
    scene_file = examples_dir / "push-right.toml"
    assert main(["plan", str(scene_file), "-o", str(out), "--plot", str(fig)]) == 0
    assert "push door" in capsys.readouterr().out
    saved = load_plan(out)
    assert saved.status == "solved" and saved.verification["ok"]
    assert fig.stat().st_size > 20_000
    assert main(["verify", str(scene_file), str(out)]) == 0
    # tamper: drive faster than allowed -> verify exits 1 and names the check
    data = json.loads(out.read_text())
    data["controls"]["v"][3] = 1.0  # (max_speed 0.6; early, far from the door and walls)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    capsys.readouterr()
    assert main(["verify", str(scene_file), str(bad)]) == 1
    err = capsys.readouterr().err
    assert "FAILED" in err and ("speed" in err or "kinematics" in err)


def test_cli_plan_reports_solver_failure_and_exits_1(examples_dir, tmp_path, capsys):
    scene = with_planner(load_scene(examples_dir / "push-left.toml"), max_iterations=3)
    result = plan(scene)
    assert result.status == "failed"
    assert "Maximum_Iterations_Exceeded" in result.message
    # through the CLI: a scene whose solver stops early fails with exit 1 and one clear line
    text = (
        (examples_dir / "push-left.toml")
        .read_text()
        .replace("[planner]\n", "[planner]\nmax_iterations = 3\n")
    )
    f = tmp_path / "short.toml"
    f.write_text(text)
    out = tmp_path / "failed.json"
    assert main(["plan", str(f), "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert "FAILED" in err and "did not converge" in err
    assert json.loads(out.read_text())["status"] == "failed"


def test_paper_formulation_is_the_papers_nlp_and_is_judged_by_the_verifier(examples_dir):
    from doorway.planning.formulation import PAPER
    from doorway.planning.guess import straight_line_guess
    from doorway.planning.transcription import build_nlp

    scene = with_planner(load_scene(examples_dir / "push-left.toml"), max_iterations=200)
    # the paper's NLP: uniform steps, no phase variables, no hard reach constraint
    nlp = build_nlp(scene, straight_line_guess(scene, 0.0), PAPER)
    assert nlp.template.nx == 4  # no phase-step states
    assert "reach" not in nlp.g_names and "clearance_mid" not in nlp.g_names
    result = plan(scene, formulation="paper")
    assert result.formulation == "paper"
    np.testing.assert_allclose(np.diff(result.t), scene.planner.dt)
    # the baseline does not converge in 200 iterations here (docs/formulation.md): it must say
    # so, keep the verifier's report, and not claim success
    assert result.status == "failed"
    assert "did not converge" in result.message
    assert result.verification is not None and not result.verification["ok"]


@pytest.fixture(scope="module")
def husky_plans(examples_dir):
    out = {}
    for name in ("husky-push", "husky-push-right"):
        scene = load_scene(examples_dir / "husky" / f"{name}.toml")
        out[name] = scene, plan(scene)
    return out


def test_husky_preset_pushes_through_a_standard_door(husky_plans):
    # a Husky A200 (990 x 670 mm) through a 36 in (0.915 m) door: its bounding disc (0.6 m
    # radius) could not pass; the footprint and the arm model can, both hinge sides
    for name, (scene, result) in husky_plans.items():
        assert scene.door.width == pytest.approx(0.915)
        assert scene.robot.shape.circumradius + scene.robot.safety_margin > scene.door.width / 2
        assert result.status == "solved", (name, result.message)
        report = verify(scene, result)
        assert report.ok
        assert report.check("arm").ok and report.metrics["max_arm_face_angle_deg"] <= 75.0
        assert result.robot == scene.robot.to_dict()


def _mirrored(p: Plan) -> Plan:
    """The plan reflected in the x axis (y, headings, door angle, turn rates and a sideways
    velocity change sign)."""
    controls = {k: (-v if k.startswith("omega") or k == "vy" else v) for k, v in p.controls.items()}
    return replace(p, y=-p.y, theta_base=-p.theta_base, theta_door=-p.theta_door,
                   controls=controls)  # fmt: skip


def test_husky_hinge_sides_differ_only_by_the_arm(husky_plans):
    """The two examples are mirror images of each other but the UR10 is not: it holds its
    wrist 1 on the left of the line from the grip to its base (the planner's wrist-1 disc).
    The left plan mirrored into the right scene keeps every rule but, at most, the arm's."""
    left_scene, left = husky_plans["husky-push"]
    right_scene, right = husky_plans["husky-push-right"]
    for scene, p in ((right_scene, _mirrored(left)), (left_scene, _mirrored(right))):
        report = verify(scene, p)
        broken = {check.name for check in report.failed}
        assert broken <= {"arm"}, report.failure_reason()


def test_covering_discs_of_a_disc_robot_give_the_old_nlp(examples_dir):
    # a disc base without an arm model keeps one covering disc at the centre and no arm rows
    from doorway.planning.formulation import ROBUST
    from doorway.planning.problem import structure_of
    from doorway.planning.transcription import template

    scene = load_scene(examples_dir / "push-left.toml")
    st = structure_of(scene, ROBUST)
    assert st.cover == 1 and not st.arm
    names = set(template(st).g_names)
    assert "arm_clearance" not in names and "arm_side" not in names
    assert scene.robot.shape.cover.centers == ((0.0, 0.0),)
    assert scene.robot.clearance_radius == pytest.approx(
        scene.robot.radius + scene.robot.safety_margin
    )


@pytest.mark.parametrize("objective", ["effort", "time"])
def test_the_door_waits_for_the_arm_to_reach_the_handle(objective):
    """A robot that starts 1.26 m from the handle: the plan does not move the door before
    REACH_TIME, the arm's time from stowed to the handle (scene-0006 of bench --simulate --seed
    0; before 2026-12-17 its plan opened the door at 1.5 s and the grasp closed only after the
    opening)."""
    from doorway.benchmark import FamilySettings, generate_scenes
    from doorway.planning.formulation import REACH_TIME

    scene = generate_scenes(7, 0, FamilySettings(arm_reach=True))[6]
    p = plan(with_planner(scene, objective=objective))
    assert p.status == "solved", p.message
    (contact,) = p.contacts
    assert contact.t_start >= REACH_TIME - 1e-4  # (the solver's tolerance, with free phases)
    early = p.t <= REACH_TIME - 1e-4
    assert early.sum() >= 2
    np.testing.assert_allclose(p.theta_door[early], scene.door.closed_angle, atol=1e-6)


def test_the_midpoint_attempt_keeps_the_arm_off_the_wall_between_knots():
    """scene-0349 of `bench --n 500 --seed 0` (a push, the UR10 on a rectangle) at the default
    50 knots: the knots-only NLP lets the wrist-1 disc sweep 4 mm into the wall between two
    knots, which the verifier rejects; the midpoint attempt holds the arm's clearance rows at
    every interval's midpoint too and verifies. Before those rows every attempt failed."""
    from doorway.benchmark import generate_scenes

    scene = generate_scenes(350, 0)[349]
    assert scene.robot.arm_radius > 0.0 and scene.planner.steps == 50
    p = plan(scene)
    assert p.status == "solved", p.message
    assert verify(scene, p).check("arm").ok
    first, *_, last = p.solver["attempts"]
    assert not first["midpoint_clearance"] and not first["verified"]
    assert last["midpoint_clearance"] and last["verified"]
