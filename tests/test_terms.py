"""The NLP's named terms: which a structure has, their rows' order, their parameters."""

from __future__ import annotations

import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from doorway import load_scene
from doorway.planning.formulation import PAPER, ROBUST
from doorway.planning.guess import three_phase_guess
from doorway.planning.problem import Structure, problem_for, structure_of
from doorway.planning.terms.base import EVERY, Param, Problem, constraint
from doorway.planning.transcription import build_nlp, template


def _stage_names(tp, k: int) -> list[str]:
    """The term names of knot k's rows, in order (each name once)."""
    n_first, n_mid = tp.stages["first"].size1_out(0), tp.stages["middle"].size1_out(0)
    start = 0 if k == 0 else n_first + n_mid * (k - 1)
    size = n_first if k == 0 else n_mid
    return list(dict.fromkeys(tp.g_names[start : start + size]))


def test_the_structure_decides_the_terms():
    disc = Structure(ROBUST, "unicycle", 12, obstacles=1)
    names = problem_for(disc).names()
    assert names[0] == "dynamics" and "reach" in names and "manipulation" not in names
    assert "contact_side" in names  # every phased plan keeps the mount in front of the held face
    arm = {"arm_clearance", "wrist_clearance", "arm_side"}
    assert not {*arm, "speed", "bounds", "duration", "time"} & set(names)
    full = Structure(ROBUST, "omni", 12, 0, "time", bounded=True, cover=5, arm=True)
    assert {*arm, "speed", "bounds", "duration", "time"} <= set(problem_for(full).names())
    paper = problem_for(replace(disc, formulation=PAPER)).names()
    assert "manipulation" in paper and "terminal" in paper
    assert not {"reach", "contact_side", "goal", "door_closed", "door_open", "door_range"} & set(
        paper
    )
    assert "clearance_mid" not in paper  # the paper keeps clearance at the knots only


def test_rows_follow_the_order_of_the_terms():
    # the row order is part of the NLP (the solvers' pivoting follows it): a stage's rows are its
    # terms' rows in the order problem_for adds them
    st = Structure(ROBUST, "omni", 12, 1, bounded=True, cover=2, arm=True)
    tp = template(st)
    assert _stage_names(tp, 0) == [
        "dynamics",
        "start",
        "door_closed",
        "reach",
        "speed",
        "clearance_mid",
        "arm_clearance_mid",
        "wrist_clearance_mid",
    ]
    middle = ["dynamics", "clearance", "bounds", "reach", "contact_side", "arm_clearance",
              "wrist_clearance", "arm_side"]  # fmt: skip
    mid = ["clearance_mid", "arm_clearance_mid", "wrist_clearance_mid"]
    assert _stage_names(tp, 5) == [*middle, "door_range", "speed", *mid]
    assert _stage_names(tp, 12) == [*middle[1:], "goal", "door_open"]
    # clearance: each of 2 covering discs against the panel, 2 walls, 2 jamb faces and 1 disc
    assert tp.g_names.count("clearance") == 2 * 6 * 12  # 2 discs x (panel, 2 walls, 2 faces, 1)
    assert tp.g_names.count("bounds") == 4 * 12  # a disc base: its centre, R + d_s in


def test_each_term_sees_only_the_parameters_it_declares():
    problem = problem_for(Structure(ROBUST, "unicycle", 12, 0))
    reach = next(t for t in problem.terms if t.name == "reach")
    visible = problem.symbols(reach)
    assert {"hinge", "arm_mount", "reach_mid", "swing"} <= set(visible)
    assert "wall0_a" not in visible and "goal" not in visible
    # the contact point along the panel is the knot's (a per-stage parameter), not the scene's
    assert "handle_distance" not in visible


def test_parameters_are_packed_by_name(examples_dir):
    scene = load_scene(examples_dir / "pull-omni.toml")  # with a disc obstacle
    nlp = build_nlp(scene, three_phase_guess(scene, 1 / 16), ROBUST)
    params = nlp.template.params

    def value(name: str) -> np.ndarray:
        i, n = params.slots[name]
        return nlp.p[i : i + n]

    np.testing.assert_array_equal(value("hinge"), scene.door.hinge)
    start = scene.start
    np.testing.assert_array_equal(value("start"), [start.x, start.y, start.heading])
    assert value("disc0_r")[0] == pytest.approx(
        scene.robot.clearance_radius + scene.obstacles[0].radius
    )
    assert value("inv_swing")[0] == pytest.approx(1.0 / scene.door.swing)
    assert set(params.slots) == {*params.declared, "stage"}  # every value comes from a Param


def test_a_problem_refuses_a_term_twice_and_a_parameter_of_two_sizes():
    problem = Problem(nu=3)
    term = constraint("extra", lambda s, p: p["k"] * s.x[0], 0.0, math.inf, EVERY)
    problem.add(replace(term, params=(Param("k", 1, lambda d: 1.0),)))
    with pytest.raises(ValueError, match="added twice"):
        problem.add(term)
    with pytest.raises(ValueError, match="two sizes"):
        problem.add(replace(term, name="other", params=(Param("k", 2, lambda d: [1, 2]),)))
    with pytest.raises(ValueError, match="needs bounds"):
        replace(term, lower=None, upper=None, phase="manipulate")


def test_a_phase_term_is_zero_outside_its_phase(examples_dir):
    scene = load_scene(examples_dir / "pull-left.toml")
    guess = three_phase_guess(scene, 1 / 16)
    nlp = build_nlp(scene, guess, ROBUST)
    tp = nlp.template
    g = np.asarray(ca.Function("g", [tp.w, tp.p], [tp.g])(nlp.w0, nlp.p)).ravel()
    names = np.array(tp.g_names)
    reach = g[tp.reach_rows]
    manip = np.zeros(tp.n_steps + 1, dtype=bool)
    manip[nlp.reach_knots] = True
    assert np.all(reach[~manip] == 0.0) and np.any(reach[manip] != 0.0)
    assert np.all(np.abs(g[names == "door_range"]) <= 0.5)
    assert structure_of(scene, ROBUST) == tp.structure


def test_the_wrist_rows_agree_with_the_verifiers_own_wrist_geometry():
    """The planner's wrist-1 disc (terms.grasp) and the verifier's (doorway.verify, its own
    code; a smaller disc about the same centre) put that centre at the same distance from the
    walls at random held poses: within a quarter of the wall's half-thickness near a jamb's
    corner (the planner's slab model), otherwise 1 mm."""
    import tomllib

    from doorway.planning.terms.grasp import WRIST_MARGIN
    from doorway.scene import parse_scene
    from doorway.verify import WRIST_1_RADIUS, _door_geometry, _wrist_1_gaps
    from robot_scenes import H915

    scene = parse_scene(tomllib.loads(H915), default_name="h915")
    guess = three_phase_guess(scene, 1 / 16)
    nlp = build_nlp(scene, guess, ROBUST)
    tp = nlp.template
    assert tp.structure.arm
    rng = np.random.default_rng(7)
    knots = nlp.reach_knots[1:-1]
    w = nlp.w0.copy()
    door, robot = scene.door, scene.robot
    sigma = rng.uniform(0.0, 1.0, knots.size)
    angle = door.closed_angle + door.swing * sigma
    handle = np.asarray(door.hinge) + door.handle_distance * np.column_stack(
        [np.cos(angle), np.sin(angle)]
    )
    wall_normal = np.array([-math.sin(door.closed_angle), math.cos(door.closed_angle)])
    side = np.sign(np.dot([scene.start.x - door.hinge[0], scene.start.y - door.hinge[1]],
                          wall_normal))  # fmt: skip
    normal = side * np.column_stack([-np.sin(angle), np.cos(angle)])  # the start-side face
    grip = handle + door.handle_offset * normal
    turn = rng.uniform(-1.4, 1.4, knots.size)  # arm direction off the face normal [rad]
    u = np.column_stack(
        [
            np.cos(turn) * normal[:, 0] - np.sin(turn) * normal[:, 1],
            np.sin(turn) * normal[:, 0] + np.cos(turn) * normal[:, 1],
        ]
    )
    mount = grip + rng.uniform(0.6, 1.1, (knots.size, 1)) * u
    heading = rng.uniform(-math.pi, math.pi, knots.size)
    for i, k in enumerate(knots):
        cols = tp.state_cols(int(k))
        mx, my = robot.arm_mount
        c, s_ = math.cos(heading[i]), math.sin(heading[i])
        w[cols.start + 0] = mount[i, 0] - (c * mx - s_ * my)
        w[cols.start + 1] = mount[i, 1] - (s_ * mx + c * my)
        w[cols.start + 2] = heading[i]
        w[cols.start + 3] = sigma[i]
    g = np.asarray(ca.Function("g", [tp.w, tp.p], [tp.g])(w, nlp.p)).ravel()
    rows = g[np.array(tp.g_names) == "wrist_clearance"].reshape(tp.n_steps, 4)[knots - 1]
    from doorway.planning.terms.grasp import WRIST_RADIUS

    r = WRIST_RADIUS + WRIST_MARGIN
    half_wall = 0.5 * scene.wall_thickness
    extra = np.array([r + half_wall, r, r + half_wall, r])  # wall 0, jamb 0, wall 1, jamb 1
    # the disc centre's distance to the nearest slab, from each side's own rows and radius
    planner = (np.sqrt(np.maximum(rows + extra**2, 0.0)) - extra).min(axis=1) + r
    gap = _wrist_1_gaps(scene, _door_geometry(scene), mount, grip)
    verifier = gap + WRIST_1_RADIUS
    assert np.any(gap < 0.0) and np.any(gap > 0.05)  # both sides of the boundary
    np.testing.assert_allclose(planner, verifier, atol=0.25 * half_wall + 1e-3)


def test_the_bounds_rows_hold_the_whole_footprint_in_the_box():
    """``[bounds]`` hold the whole base: the Husky NLP's bounds rows are its 990 x 670 mm box's
    corners' distances inside the box, less the safety margin, at random poses (this test's
    own corners), on both sides of the boundary. (The rows held the base centre alone until
    2026-12-17: a corner could stand 0.6 m out.)"""
    import tomllib

    from doorway.scene import parse_scene
    from robot_scenes import H915

    data = tomllib.loads(H915)
    data["bounds"] = {"x": [-3.0, 3.0], "y": [-1.2, 1.2]}
    data["goal"]["pose"] = [2.2, 0.0, 0.0]
    scene = parse_scene(data, default_name="h915-corridor")
    nlp = build_nlp(scene, three_phase_guess(scene, 1 / 16), ROBUST)
    tp = nlp.template
    assert tp.structure.vertices == 4
    rng = np.random.default_rng(11)
    w = nlp.w0.copy()
    n = tp.n_steps
    x = rng.uniform(-2.9, 2.9, n + 1)
    y = rng.choice([-1, 1], n + 1) * rng.uniform(0.4, 1.0, n + 1)  # near the box's long sides
    heading = rng.uniform(-math.pi, math.pi, n + 1)
    for k in range(1, n + 1):
        cols = tp.state_cols(k)
        w[cols.start : cols.start + 3] = (x[k], y[k], heading[k])
    g = np.asarray(ca.Function("g", [tp.w, tp.p], [tp.g])(w, nlp.p)).ravel()
    rows = g[np.array(tp.g_names) == "bounds"].reshape(n, 4, 4)  # knot, corner, side
    corners = np.array(scene.robot.footprint)
    c, s_ = np.cos(heading[1:])[:, None], np.sin(heading[1:])[:, None]
    cx = x[1:, None] + c * corners[None, :, 0] - s_ * corners[None, :, 1]
    cy = y[1:, None] + s_ * corners[None, :, 0] + c * corners[None, :, 1]
    (x0, x1), (y0, y1) = scene.bounds
    inside = np.stack([cx - x0, x1 - cx, cy - y0, y1 - cy], axis=-1)  # knot, corner, side
    np.testing.assert_allclose(rows, inside - scene.robot.safety_margin, atol=1e-12)
    assert np.any(inside.min(axis=(1, 2)) < 0.0) and np.any(rows.min(axis=(1, 2)) > 0.0)


@pytest.mark.parametrize("paper", [True, False], ids=["paper-centre", "robust-disc"])
def test_the_bounds_rows_of_a_disc_base_and_of_the_paper(paper):
    """A disc base's bounds rows are its centre's distances inside the box less R + d_s (the
    whole disc, as from a wall); the paper formulation keeps its state box (eqs. 14-15), the
    centre itself, for any base."""
    from doorway.kinematics import unwrap_near
    from doorway.planning.guess import straight_line_guess

    scene = load_scene("examples/push-left.toml")
    form = PAPER if paper else ROBUST
    if paper:
        heading = unwrap_near(scene.goal.heading, scene.start.heading)
        guess = straight_line_guess(scene, heading)
    else:
        guess = three_phase_guess(scene, 1 / 16)
    nlp = build_nlp(scene, guess, form)
    tp = nlp.template
    assert tp.structure.vertices == 0
    rng = np.random.default_rng(3)
    w = nlp.w0.copy()
    n = tp.n_steps
    xy = rng.uniform(-3.0, 3.0, (n + 1, 2))
    for k in range(1, n + 1):
        cols = tp.state_cols(k)
        w[cols.start : cols.start + 2] = xy[k]
    g = np.asarray(ca.Function("g", [tp.w, tp.p], [tp.g])(w, nlp.p)).ravel()
    rows = g[np.array(tp.g_names) == "bounds"].reshape(n, 4)
    (x0, x1), (y0, y1) = scene.bounds
    x, y = xy[1:, 0], xy[1:, 1]
    inset = 0.0 if paper else scene.robot.radius + scene.robot.safety_margin
    expected = np.column_stack([x - x0, x1 - x, y - y0, y1 - y]) - inset
    np.testing.assert_allclose(rows, expected, atol=1e-12)


def test_the_arm_rows_at_the_midpoints_are_the_knot_rows_half_a_step_on():
    """arm_clearance_mid / wrist_clearance_mid: zero on the steps where the door is held; on a
    step whose input is zero the half-step state is the knot's, so they equal the knot's rows;
    with the guess's input they differ (they are taken half a step on)."""
    import tomllib

    from doorway.scene import parse_scene
    from robot_scenes import H915

    scene = parse_scene(tomllib.loads(H915), default_name="h915")
    nlp = build_nlp(scene, three_phase_guess(scene, 1 / 16), ROBUST)
    tp = nlp.template
    names = np.array(tp.g_names)
    g_of = ca.Function("g", [tp.w, tp.p], [tp.g])
    moving = nlp.door_moving
    w = nlp.w0.copy()
    still = np.flatnonzero(moving)[1:-1]  # middle stages: knot k's rows and step k's rows
    for k in still:
        w[tp.control_cols(int(k))] = 0.0
    g_still = np.asarray(g_of(w, nlp.p)).ravel()
    g_guess = np.asarray(g_of(nlp.w0, nlp.p)).ravel()
    for term, knot_term, size in (("wrist_clearance_mid", "wrist_clearance", 4),
                                  ("arm_clearance_mid", "arm_clearance", 4)):  # fmt: skip
        mid = g_still[names == term].reshape(tp.n_steps, size)
        at_knot = g_still[names == knot_term].reshape(tp.n_steps, size)  # knots 1..N
        assert np.all(mid[~moving] == 0.0)
        np.testing.assert_allclose(mid[still], at_knot[still - 1], rtol=1e-12, atol=1e-12)
        moved = g_guess[names == term].reshape(tp.n_steps, size)[still]
        assert np.max(np.abs(moved - at_knot[still - 1])) > 1e-4
