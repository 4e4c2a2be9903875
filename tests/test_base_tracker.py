"""Base-tracking NMPC: closed loop on an ideal kinematic base, backends, derivatives, settings.

Thresholds come from measurements (benchmarks/tracker.md): from the plan's own start pose the
largest error on the example plans is 0.34-1.05 cm (0.34-0.58 cm until the pulls' plans got
the reach time and the release; 0.99 cm on pull-left's plan of 67c04fa, 1.05 cm on this one)
and the final error below 0.02 mm with every backend; from a 0.3 m / 0.3 rad offset the error
is 5-6 cm after 3 s and below 1.3 cm after 10 s.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from doorway.base_tracker import (
    TRACKER_SOLVERS,
    BaseTracker,
    TrackerError,
    TrackerSettings,
    base_step,
    base_step_function,
    kinematic_closed_loop,
    reference,
)
from doorway.verify import arc_displacement

EXAMPLES = ("push-left", "pull-left", "pull-omni")
MAX_ERROR_M = 0.015  # [m] largest error, started on the plan (measured <= 0.0105)
FINAL_ERROR_M = 0.001  # [m] error 2 s after the plan ends (measured < 2e-5)
OFFSET = (0.0, 0.3, 0.3)  # [m, m, rad] initial pose error of the recovery test


def settings_for(scene, **kw) -> TrackerSettings:
    return TrackerSettings.from_scene(scene, **kw)


@pytest.mark.parametrize("solver", TRACKER_SOLVERS)
@pytest.mark.parametrize("name", EXAMPLES)
def test_tracks_plan_closely(solved, name, solver):
    scene, plan = solved(name)
    run = kinematic_closed_loop(BaseTracker(plan, settings_for(scene, solver=solver)))
    assert run.failures == 0
    assert run.max_error_m < MAX_ERROR_M, f"max error {run.max_error_m:.4f} m"
    assert run.final_error_m < FINAL_ERROR_M, f"final error {run.final_error_m:.5f} m"
    u = run.inputs
    if plan.drive == "unicycle":
        assert np.all(np.abs(u[:, 0]) <= scene.robot.max_speed + 1e-6)
    else:
        assert np.all(np.hypot(u[:, 0], u[:, 1]) <= scene.robot.max_speed + 1e-5)
    assert np.all(np.abs(u[:, -1]) <= scene.robot.max_turn_rate + 1e-6)


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("name", EXAMPLES)
def test_recovers_from_initial_offset(solved, name, sign):
    scene, plan = solved(name)
    offset = tuple(sign * v for v in OFFSET)
    run = kinematic_closed_loop(BaseTracker(plan, settings_for(scene, solver="rti")), offset)
    assert run.failures == 0
    err_3s = run.error_m[np.searchsorted(run.t, 3.0)]
    assert err_3s < 0.10, f"error {err_3s:.3f} m at 3 s"
    assert run.error_m[run.t >= 10.0].max() < 0.02
    assert run.final_error_m < 0.002

    # the same start with the plan's inputs replayed open loop stays off by the offset
    vf, vl = plan.body_velocity
    pose = np.array([plan.x[0], plan.y[0], plan.theta_base[0]]) + offset
    for k in range(np.searchsorted(plan.t, 3.0)):
        dt, om = plan.dt[k], plan.controls["omega_base"][k]
        dx, dy = arc_displacement(pose[2], om, vf[k], vl[k], dt)
        pose = pose + np.array([dx, dy, om * dt])
    open_loop = math.hypot(pose[0] - plan.x[k + 1], pose[1] - plan.y[k + 1])
    assert open_loop > 3.0 * err_3s


def test_fatrop_and_ipopt_agree_on_the_same_problem(solved):
    scene, plan = solved("push-left")
    pose = (plan.x[10] + 0.05, plan.y[10] - 0.08, plan.theta_base[10] + 0.2)
    t = float(plan.t[10])
    u = {}
    for solver in ("fatrop", "ipopt"):
        u[solver], info = BaseTracker(plan, settings_for(scene, solver=solver)).step(t, pose)
        assert info.success, info.status
    np.testing.assert_allclose(u["fatrop"], u["ipopt"], atol=1e-4)
    # iterated to convergence, the single-shooting Gauss-Newton QPs reach the same optimum
    rti = BaseTracker(plan, settings_for(scene, solver="rti", rti_iterations=30))
    u_rti, info = rti.step(t, pose)
    assert info.success, info.status
    np.testing.assert_allclose(u_rti, u["ipopt"], atol=1e-4)


def test_omni_backends_agree_with_speed_limit_active(solved):
    scene, plan = solved("pull-omni")
    k = int(np.argmax(np.hypot(plan.controls["vx"], plan.controls["vy"])))
    pose = (plan.x[k] - 0.2, plan.y[k] + 0.1, plan.theta_base[k])  # behind: wants full speed
    u = {}
    for solver, extra in (("fatrop", {}), ("ipopt", {}), ("rti", {"rti_iterations": 30})):
        tracker = BaseTracker(plan, settings_for(scene, solver=solver, **extra))
        u[solver], info = tracker.step(float(plan.t[k]), pose)
        assert info.success, (solver, info.status)
    assert math.hypot(u["ipopt"][0], u["ipopt"][1]) == pytest.approx(scene.robot.max_speed, 1e-4)
    np.testing.assert_allclose(u["fatrop"], u["ipopt"], atol=1e-4)
    np.testing.assert_allclose(u["rti"], u["ipopt"], atol=1e-4)


def _fd_jacobian(fn: ca.Function, w: np.ndarray, p: np.ndarray, h: float = 1e-6) -> np.ndarray:
    cols = []
    for i in range(len(w)):
        e = np.zeros_like(w)
        e[i] = h
        hi = np.asarray(fn(w + e, p)).ravel()
        lo = np.asarray(fn(w - e, p)).ravel()
        cols.append((hi - lo) / (2 * h))
    return np.column_stack(cols)


@pytest.mark.parametrize("solver", ["fatrop", "rti"])
@pytest.mark.parametrize("name", ["push-left", "pull-omni"])
def test_cost_and_constraint_jacobians_match_finite_differences(solved, name, solver):
    scene, plan = solved(name)
    tracker = BaseTracker(plan, settings_for(scene, solver=solver, horizon=4))
    f, g = tracker.nlp_functions()
    rng = np.random.default_rng(3)
    times = 5.0 + tracker.dt * np.arange(tracker.H + 1)
    ref_pose, ref_u = reference(plan, times)
    p = np.concatenate([ref_pose[0], ref_u[0], ref_pose.ravel(), ref_u[:-1].ravel()])
    for turn in (0.7, 1e-6):  # a real arc, and the series branch of sinc near omega = 0
        w = rng.normal(scale=0.5, size=tracker.nw)
        if solver == "rti":
            w.reshape(tracker.H, tracker.nu)[:, -1] = turn
        else:
            step = tracker.nx + tracker.nu
            for k in range(tracker.H):
                w[k * step + tracker.nx + tracker.nu - 1] = turn
        for fn in (f, g):
            if fn.numel_out(0) == 0:
                continue
            wv, pv = fn.mx_in()
            jac = ca.Function("J", [wv, pv], [ca.jacobian(fn(wv, pv), wv)])
            exact = np.asarray(jac(w, p))
            np.testing.assert_allclose(exact, _fd_jacobian(fn, w, p), rtol=1e-5, atol=1e-6)


def test_wrapped_heading_gives_the_same_input(solved):
    scene, plan = solved("pull-left")
    k = 40
    th = float(plan.theta_base[k]) + 0.1
    inputs = []
    for heading in (th, th + 2 * math.pi, th - 4 * math.pi):
        tracker = BaseTracker(plan, settings_for(scene))
        u, info = tracker.step(float(plan.t[k]), (plan.x[k], plan.y[k], heading))
        assert info.success
        assert info.heading_error_rad == pytest.approx(0.1, abs=1e-9)
        inputs.append(u)
    np.testing.assert_allclose(inputs[1], inputs[0], atol=1e-7)
    np.testing.assert_allclose(inputs[2], inputs[0], atol=1e-7)


def test_failed_solve_returns_fallback_and_counts(solved):
    scene, plan = solved("push-left")
    tracker = BaseTracker(plan, settings_for(scene, solver="ipopt", max_iterations=1))
    t = float(plan.t[20])
    u, info = tracker.step(t, (plan.x[20] + 0.4, plan.y[20] - 0.3, plan.theta_base[20] + 1.0))
    assert not info.success
    assert info.failures == tracker.failures == 1
    _, ref_u = reference(plan, [t])
    np.testing.assert_allclose(u, ref_u[0])  # first tick: no previous solution, feed-forward
    u2, info2 = tracker.step(t + tracker.dt, (plan.x[20], plan.y[20], plan.theta_base[20]))
    assert info2.failures == 2 and not info2.success
    assert np.all(np.abs(u2) <= [scene.robot.max_speed, scene.robot.max_turn_rate])


def test_reference_follows_the_plan_and_holds_after_it(solved):
    _, plan = solved("push-left")
    pose, u = reference(plan, plan.t[:-1])
    np.testing.assert_allclose(pose, np.column_stack([plan.x, plan.y, plan.theta_base])[:-1])
    np.testing.assert_allclose(u[:, 0], plan.controls["v"])
    pose_mid, _ = reference(plan, plan.t[:-1] + 0.999999 * plan.dt)
    np.testing.assert_allclose(pose_mid[:, :2], np.column_stack([plan.x, plan.y])[1:], atol=1e-5)
    after, u_after = reference(plan, [plan.t[-1], plan.t[-1] + 5.0])
    # the reference integrates the last control; the plan's knots meet the dynamics to the
    # solver's tolerance (the first attempt stops at an NLP error of 1e-4)
    np.testing.assert_allclose(
        after, [[plan.x[-1], plan.y[-1], plan.theta_base[-1]]] * 2, rtol=0, atol=1e-6
    )
    np.testing.assert_array_equal(u_after, 0.0)


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("rate_hz", 0.0),
        ("rate_hz", -20.0),
        ("rate_hz", float("nan")),
        ("horizon", 1),
        ("horizon", 2.5),
        ("solver", "acados"),
        ("max_speed", 0.0),
        ("w_position", -1.0),
        ("max_iterations", 0),
    ],
)
def test_bad_settings_name_key_and_value(key, value):
    with pytest.raises(TrackerError) as exc:
        TrackerSettings(**{key: value})
    assert f"TrackerSettings.{key} = {value!r}" in str(exc.value)


def test_refuses_a_failed_plan(solved):
    _, plan = solved("push-left")
    from dataclasses import replace

    with pytest.raises(TrackerError, match="status 'failed'"):
        BaseTracker(replace(plan, status="failed"))


def test_jit_build_is_cached_and_matches(solved, tmp_path, monkeypatch):
    from doorway.planning import codegen

    monkeypatch.setenv("DOORWAY_CACHE", str(tmp_path))
    monkeypatch.delenv("DOORWAY_COMPILE", raising=False)  # the suite may run with it at 0
    if codegen.compiler() is None:
        pytest.skip("no C compiler")
    scene, plan = solved("push-left")
    pose, t = (plan.x[30] + 0.03, plan.y[30], plan.theta_base[30]), float(plan.t[30])
    u_plain, _ = BaseTracker(plan, settings_for(scene, solver="rti")).step(t, pose)
    first = BaseTracker(plan, settings_for(scene, solver="rti", jit=True))
    libs = sorted(tmp_path.glob("rti_*.so"))  # the one cache, beside the planner's libraries
    assert len(libs) == 1
    inode = libs[0].stat().st_ino
    second = BaseTracker(plan, settings_for(scene, solver="rti", jit=True))
    assert sorted(tmp_path.glob("rti_*.so")) == libs
    assert libs[0].stat().st_ino == inode  # loaded, not compiled again
    for tracker in (first, second):
        u, info = tracker.step(t, pose)
        assert info.success
        np.testing.assert_allclose(u, u_plain, atol=1e-9)


def test_both_trackers_are_a_tracker_with_the_same_info_record(solved):
    """The simulator's Tracker protocol: name, rate, step -> (command, TrackerInfo)."""
    from dataclasses import fields

    from doorway.feedforward_tracker import FeedforwardSettings, FeedforwardTracker
    from doorway.tracker import Tracker, TrackerInfo

    scene, plan = solved("push-left")
    pose = (plan.x[10] + 0.05, plan.y[10] - 0.08, plan.theta_base[10] + 0.2)
    trackers = {
        "mpc": BaseTracker(plan, settings_for(scene, rate_hz=25.0)),
        "feedforward": FeedforwardTracker(plan, FeedforwardSettings(rate_hz=25.0)),
    }
    for name, tracker in trackers.items():
        assert isinstance(tracker, Tracker)
        assert tracker.name == name and tracker.rate_hz == 25.0
        u, info = tracker.step(float(plan.t[10]), pose)
        assert len(u) == 2 and type(info) is TrackerInfo and info.success
        assert info.tracking_error_m == pytest.approx(math.hypot(0.05, 0.08), abs=1e-9)
        assert info.heading_error_rad == pytest.approx(0.2, abs=1e-9)
        assert {f.name for f in fields(info)} >= {"solve_time_s", "step_time_s", "success"}


@pytest.mark.parametrize("drive", ["unicycle", "omni"])
def test_the_numeric_base_step_is_the_casadi_one(drive):
    """The warm start's shift steps the base in numpy; it must be the NLP's own model (the CasADi
    exact arc), straight and turning, forwards and backwards, and at a turn rate near zero."""
    rng = np.random.default_rng(3)
    casadi_step = base_step_function(drive)
    nu = 2 if drive == "unicycle" else 3
    for k in range(200):
        pose = rng.uniform(-4.0, 4.0, 3)
        u = rng.uniform(-1.0, 1.0, nu)
        if k % 4 == 0:
            u[-1] = 1e-9 * rng.uniform(-1.0, 1.0)  # (nearly) straight
        dt = rng.uniform(0.01, 0.5)
        expected = np.asarray(casadi_step(pose, u, dt)).ravel()
        np.testing.assert_allclose(base_step(drive, pose, u, dt), expected, rtol=0, atol=1e-12)


def test_the_simulations_tracker_is_the_compiled_real_time_iteration(solved, monkeypatch):
    """SimSettings.tracker_solver picks the NMPC's solver: the real-time iteration by default,
    compiled when there is a C compiler and not without one; Fatrop on request; a bad name is
    an error that names the setting."""
    from doorway.exceptions import DoorwayError
    from doorway.planning import codegen
    from doorway.simulation import SimSettings, make_tracker

    scene, p = solved("push-left")
    default = make_tracker(scene, p, SimSettings())
    assert default.name == "mpc" and default.settings.solver == "rti"
    assert default.settings.jit == (codegen.compiler() is not None)
    assert make_tracker(scene, p, SimSettings(tracker_solver="fatrop")).settings.solver == "fatrop"
    monkeypatch.setenv("DOORWAY_COMPILE", "0")
    assert codegen.compiler() is None
    assert not make_tracker(scene, p, SimSettings()).settings.jit
    with pytest.raises(DoorwayError, match=r"SimSettings\.tracker_solver = 'qp'"):
        make_tracker(scene, p, SimSettings(tracker_solver="qp"))


def test_the_tracker_solver_names_agree_everywhere():
    """simulate --tracker-solver's choices, SimSettings' and the tracker's own are one list."""
    from doorway.cli import build_parser
    from doorway.simulation import NMPC_SOLVERS

    parser = build_parser()
    (commands,) = [a for a in parser._actions if a.dest == "command" or a.choices]
    simulate = commands.choices["simulate"]
    (option,) = [a for a in simulate._actions if "--tracker-solver" in a.option_strings]
    assert set(option.choices) == set(NMPC_SOLVERS) == set(TRACKER_SOLVERS)


def test_a_tracker_whose_compile_fails_runs_uncompiled(solved, monkeypatch, tmp_path, capsys):
    """A broken compiler (one that always fails) does not stop the simulation's default
    tracker: it warns and evaluates the real-time iteration's QP data uncompiled."""
    from doorway.simulation import SimSettings, make_tracker

    scene, p = solved("push-left")
    monkeypatch.setenv("DOORWAY_CACHE", str(tmp_path))  # nothing compiled there yet
    monkeypatch.delenv("DOORWAY_COMPILE", raising=False)
    monkeypatch.setenv("CC", "false")  # /bin/false: every compile fails
    tracker = make_tracker(scene, p, SimSettings())
    assert tracker.settings.solver == "rti" and not tracker.settings.jit
    assert "the tracker runs uncompiled" in capsys.readouterr().err
    _, info = tracker.step(float(p.t[10]), (p.x[10], p.y[10], p.theta_base[10]))
    assert info.success


def test_a_failed_plan_is_refused_without_the_compile_warning(solved, capsys):
    """Only a failed compile falls back to the uncompiled tracker; any other refusal (here a
    plan that is not solved) is raised as it is, with no warning about compiling."""
    from dataclasses import replace

    from doorway.simulation import SimSettings, make_tracker

    scene, p = solved("push-left")
    with pytest.raises(TrackerError, match="status 'failed'"):
        make_tracker(scene, replace(p, status="failed"), SimSettings())
    assert "uncompiled" not in capsys.readouterr().err
