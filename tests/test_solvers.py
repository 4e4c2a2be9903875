"""Solver backends, the per-structure template cache, and the time objective."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from doorway.planning import solvers
from doorway.planning.formulation import ROBUST
from doorway.planning.guess import three_phase_guess
from doorway.planning.planner import plan, with_planner
from doorway.planning.problem import structure_of
from doorway.planning.terms.base import MOVING
from doorway.planning.transcription import build_nlp, template
from doorway.scene import load_scene


@pytest.mark.skipif("fatrop" not in solvers.BACKENDS, reason="casadi without Fatrop")
@pytest.mark.parametrize("name", ["push-left", "pull-left", "pull-omni"])
def test_ipopt_and_fatrop_agree_on_the_same_nlp(examples_dir, name):
    scene = load_scene(examples_dir / f"{name}.toml")
    nlp = build_nlp(scene, three_phase_guess(scene), ROBUST)
    a = solvers.solve_nlp(nlp, "ipopt")
    b = solvers.solve_nlp(nlp, "fatrop")
    assert a.found and b.found, (a.return_status, b.return_status)
    assert b.cost == pytest.approx(a.cost, rel=1e-4)
    _, sa, _ = nlp.unpack(a.w)
    _, sb, _ = nlp.unpack(b.w)
    # the same base path to millimetres; pull-left's NLP (with its [bounds] box, which holds
    # the whole disc since 2026-12-17 and is nowhere active) is flat enough that the two stop
    # 1.4 cm apart at costs equal to 1e-4 (without the box they agree to 1e-5 m)
    tol = 2e-2 if name == "pull-left" else 5e-3
    assert np.max(np.abs(sa[:, :2] - sb[:, :2])) < tol


def test_scenes_of_one_structure_share_the_template_and_the_built_solver(examples_dir):
    left = load_scene(examples_dir / "push-left.toml")
    right = load_scene(examples_dir / "push-right.toml")
    assert structure_of(left, ROBUST) == structure_of(right, ROBUST)
    assert template(structure_of(left, ROBUST)) is template(structure_of(right, ROBUST))
    plan(left)
    again = plan(right)
    assert again.status == "solved"
    assert again.solver["attempts"][0]["build_time_s"] == 0.0  # nothing built for this scene


def test_declaring_a_new_structure_is_counted_once_as_its_build(examples_dir, monkeypatch):
    """A new structure's template is declared once per process (~30 ms for a footprint with an
    arm): the NLP says so, the planner counts it in the attempt's build time (with the solver's
    build or load), and a second scene of the structure declares nothing."""
    from functools import lru_cache

    from doorway.planning import transcription

    # an empty template cache of its own, whatever the session declared before
    monkeypatch.setattr(transcription, "template", lru_cache(8)(template.__wrapped__))
    scene = load_scene(examples_dir / "push-left.toml")
    guess = three_phase_guess(scene, 1 / 16)
    first = build_nlp(scene, guess, ROBUST)
    again = build_nlp(scene, guess, ROBUST)
    assert first.declare_time_s > 0.0 and again.declare_time_s == 0.0
    assert first.template is again.template
    monkeypatch.setattr(transcription, "template", lru_cache(8)(template.__wrapped__))
    attempt = plan(scene).solver["attempts"][0]
    assert attempt["declare_time_s"] > 0.0
    assert attempt["build_time_s"] >= attempt["declare_time_s"]
    assert plan(scene).solver["attempts"][0]["declare_time_s"] == 0.0


def test_a_different_obstacle_count_is_another_structure(examples_dir):
    from dataclasses import replace

    from doorway.scene import Obstacle

    scene = load_scene(examples_dir / "push-left.toml")
    other = replace(scene, obstacles=(Obstacle((-1.5, 1.2), 0.1),))
    assert structure_of(scene, ROBUST) != structure_of(other, ROBUST)
    tp = template(structure_of(other, ROBUST))
    # door, 2 walls, 2 jamb faces, 1 disc
    assert tp.g_names.count("clearance") == 6 * scene.planner.steps


def test_parameters_carry_the_scene_so_one_template_plans_a_moved_scene(examples_dir):
    # without its [bounds] box: an axis-aligned box does not turn with the scene
    # (Scene.transformed drops it), so with it the two would be different NLPs
    scene = replace(load_scene(examples_dir / "pull-left.toml"), bounds=None)
    moved = scene.transformed(0.7, (3.0, -2.0))
    p0, p1 = plan(scene), plan(moved)
    assert p0.status == p1.status == "solved"
    c, s = np.cos(0.7), np.sin(0.7)
    x = c * p0.x - s * p0.y + 3.0
    y = s * p0.x + c * p0.y - 2.0
    # equal up to where the solver stopped (tolerance 1e-4; the costs agree to 1e-5 relative):
    # a parameter that did not follow the scene moves the plan by centimetres
    assert np.max(np.hypot(x - p1.x, y - p1.y)) < 2e-3


@pytest.mark.parametrize("name", ["push-left", "pull-right"])
def test_time_objective_is_faster_and_still_verified(examples_dir, name):
    from doorway.benchmark import duration_strict_lower_bound
    from doorway.planning.formulation import REACH_TIME, RELEASE_TIME

    scene = load_scene(examples_dir / f"{name}.toml")
    fast = plan(with_planner(scene, objective="time"))
    slow = plan(scene)
    assert fast.status == slow.status == "solved", fast.message
    assert slow.duration == pytest.approx(scene.planner.duration)
    # (the arm's 3 s to reach the handle, REACH_TIME, and a pull's 2.5 s release stay in it)
    assert fast.duration < 0.7 * slow.duration
    assert fast.contacts[0].t_start >= REACH_TIME - 1e-6
    assert fast.duration >= duration_strict_lower_bound(scene, fast.x, fast.y)
    if scene.door_type == "pull":  # the base stands still RELEASE_TIME after the door's last
        # motion (until 2026-12-22 the release shared the exit's step: 1.5 s on pull-right)
        after = fast.t >= fast.contacts[0].t_end - 1e-9
        after &= fast.t <= fast.contacts[0].t_end + RELEASE_TIME - 1e-6
        assert np.ptp(fast.x[after]) < 1e-6 and np.ptp(fast.y[after]) < 1e-6


def test_time_objective_needs_the_robust_formulation(examples_dir, tmp_path):
    from doorway.exceptions import SceneError

    text = (examples_dir / "push-left.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text + '\nformulation = "paper"\nobjective = "time"\n')
    with pytest.raises(SceneError, match=r"objective = 'time' needs formulation"):
        load_scene(bad)


def test_unknown_backend_is_refused_with_the_choices(examples_dir):
    from doorway.exceptions import DoorwayError

    scene = load_scene(examples_dir / "push-left.toml")
    nlp = build_nlp(scene, three_phase_guess(scene), ROBUST)
    with pytest.raises(DoorwayError, match="choose one of ipopt"):
        solvers.solve_nlp(nlp, "snopt")


def test_cascade_falls_back_when_the_first_attempt_fails(examples_dir):
    from doorway.planning.planner import Attempt

    scene = load_scene(examples_dir / "pull-left.toml")
    starved = (
        Attempt(1 / 16, 0, warm=True, max_iterations=3, solver="ipopt"),
        Attempt(1.0, 0, warm=False, solver="ipopt"),
    )
    result = plan(scene, cascade=starved)
    assert result.status == "solved"
    first, second = result.solver["attempts"]
    # a non-converged attempt is never returned as solved, even when its iterate happens to
    # pass the verifier; the cascade moves on to the next attempt
    assert first["return_status"] == "Maximum_Iterations_Exceeded"
    assert second["verified"] and second["return_status"] == "Solve_Succeeded"
    assert result.solver["return_status"] == "Solve_Succeeded"


@pytest.mark.skipif("fatrop" not in solvers.BACKENDS, reason="casadi without Fatrop")
def test_auto_falls_back_from_fatrop_to_ipopt(examples_dir):
    from doorway.planning.planner import CASCADE, Attempt

    scene = load_scene(examples_dir / "pull-left.toml")
    assert scene.planner.solver == "auto" and CASCADE[0].solver == "fatrop"
    starved = (
        Attempt(1 / 16, 0, warm=True, max_iterations=3),  # Fatrop under "auto"
        Attempt(1 / 16, 0, warm=True, max_iterations=300, solver="ipopt"),
    )
    result = plan(scene, cascade=starved)
    first, second = result.solver["attempts"]
    assert (first["solver"], first["return_status"]) == ("fatrop", "Maximum_Iterations_Exceeded")
    assert second["solver"] == "ipopt" and second["verified"]
    assert result.status == "solved" and result.solver["name"] == "ipopt"
    # a scene that asks for one backend gets it on every attempt (the repeat is skipped)
    forced = plan(with_planner(scene, solver="fatrop"), cascade=starved)
    assert [a["solver"] for a in forced.solver["attempts"]] == ["fatrop", "fatrop"]


def test_bounds_are_constants_of_the_structure(examples_dir):
    # scenes of one structure differ only in p and the guess, so one built solver serves all
    # (CasADi's Fatrop interface resets its options whenever the bounds change)
    a = load_scene(examples_dir / "push-left.toml")
    b = load_scene(examples_dir / "pull-right.toml")
    b = replace(b, robot=replace(b.robot, radius=0.28), planner=a.planner)
    na = build_nlp(a, three_phase_guess(a), ROBUST)
    nb = build_nlp(b, three_phase_guess(b), ROBUST)
    assert na.template is nb.template
    for key in ("lbw", "ubw", "lbg", "ubg"):
        np.testing.assert_array_equal(getattr(na, key), getattr(nb, key))
    assert not np.array_equal(na.p, nb.p)
    solvers.clear_cache()
    for nlp in (na, nb):
        assert solvers.solve_nlp(nlp, "ipopt", 300, warm=True).found
    assert len(solvers._CACHE) == 1


def test_no_door_angle_constraint_can_only_hold_with_equality(examples_dir):
    # a held door's sigma is pinned to 0 or 1 by the dynamics; a bound 0 <= sigma <= 1 there
    # would leave the interior-point solvers no interior. So sigma has no bounds, the start and
    # the end are equality rows, and the range is a row only where the door moves.
    scene = load_scene(examples_dir / "pull-right.toml")
    guess = three_phase_guess(scene)
    nlp = build_nlp(scene, guess, ROBUST)
    tp = nlp.template
    sigma = [tp.state_cols(k).start + 3 for k in range(tp.n_steps + 1)]
    assert np.all(np.isinf(nlp.lbw[sigma])) and np.all(np.isinf(nlp.ubw[sigma]))
    names = np.array(nlp.g_names)
    assert list(names).count("door_closed") == 1 and list(names).count("door_open") == 1
    result = solvers.solve_nlp(nlp, "ipopt", 300, warm=True)
    assert result.found
    _, states, _ = nlp.unpack(result.w)
    opening = (states[:, 3] - scene.door.closed_angle) / scene.door.swing
    assert opening[0] == pytest.approx(0.0, abs=1e-8)
    assert opening[-1] == pytest.approx(1.0, abs=1e-8)
    assert opening.min() >= -1e-6 and opening.max() <= 1 + 1e-6
    # the range rows: active (sigma - 1/2) inside the manipulation phase, 0 elsewhere
    g = np.asarray(ca.Function("g", [tp.w, tp.p], [tp.g])(result.w, nlp.p)).ravel()
    k0, n_man = guess.phases[0], guess.phases[1]
    free = np.zeros(tp.n_steps + 1, dtype=bool)
    free[k0 + 1 : k0 + n_man] = True
    stage = nlp.p[tp.n_global_params :].reshape(tp.n_steps + 1, tp.n_stage_params)
    interior = MOVING + 2  # the column of PHASES[1] (after the one-hot piece, moving, PHASES[0])
    np.testing.assert_array_equal(stage[:, interior].astype(bool), free)
    rows = g[names == "door_range"]  # one per middle knot, k = 1 .. N-1
    assert np.all(nlp.lbg[names == "door_range"] == -0.5)
    assert np.all(nlp.ubg[names == "door_range"] == 0.5)
    for row in ("door_closed", "door_open"):
        assert nlp.lbg[names == row] == nlp.ubg[names == row] == 0.0
    np.testing.assert_allclose(rows[~free[1:-1]], 0.0, atol=1e-12)
    np.testing.assert_allclose(rows[free[1:-1]], opening[1:-1][free[1:-1]] - 0.5, atol=1e-9)


@pytest.mark.skipif("fatrop" not in solvers.BACKENDS, reason="casadi without Fatrop")
def test_fatrop_keeps_its_iteration_limit_on_the_next_scene(examples_dir):
    # CasADi's Fatrop interface forgets its options when the constraint bounds change; the
    # cache must not hand the second scene a solver that has dropped the limit
    for name in ("push-left", "pull-right"):
        scene = load_scene(examples_dir / f"{name}.toml")
        nlp = build_nlp(scene, three_phase_guess(scene), ROBUST)
        result = solvers.solve_nlp(nlp, "fatrop", max_iterations=5)
        assert result.iterations <= 6, (name, result.iterations)
        assert not result.found


@pytest.mark.skipif("fatrop" not in solvers.BACKENDS, reason="casadi without Fatrop")
def test_fatrop_keeps_its_iteration_limit_when_variable_bounds_change(examples_dir):
    # the interface also resets its options on new lbx/ubx: edited variable bounds get their
    # own solver, never one that has dropped the limit
    scene = load_scene(examples_dir / "push-left.toml")
    nlp = build_nlp(scene, three_phase_guess(scene), ROBUST)
    assert solvers.solve_nlp(nlp, "fatrop", max_iterations=5).iterations <= 6
    nlp.ubw[nlp.template.door_rate_cols] = 0.0  # the door may never move
    nlp.lbw[nlp.template.door_rate_cols] = 0.0
    result = solvers.solve_nlp(nlp, "fatrop", max_iterations=5)
    assert result.iterations <= 6 and not result.found


@pytest.mark.skipif("fatrop" not in solvers.BACKENDS, reason="casadi without Fatrop")
def test_an_infeasible_nlp_is_not_found_by_either_backend(examples_dir):
    scene = load_scene(examples_dir / "pull-right.toml")
    nlp = build_nlp(scene, three_phase_guess(scene), ROBUST)
    nlp.ubw[nlp.template.door_rate_cols] = 0.0  # the door may never move: it cannot open
    nlp.lbw[nlp.template.door_rate_cols] = 0.0
    for backend in ("ipopt", "fatrop"):
        result = solvers.solve_nlp(nlp, backend, max_iterations=300)
        assert not result.found, (backend, result.return_status)
