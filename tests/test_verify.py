"""Tests of the independent plan verifier on hand-made plans (no planner involved)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from doorway.exceptions import PlanFileError
from doorway.plan import Plan
from doorway.scene import Obstacle, Scene, load_scene
from doorway.verify import (
    CLEARANCE_TOL,
    GOAL_TOL,
    MAX_FINE_SAMPLES,
    MAX_SAMPLE_INTERVAL,
    MIN_SUBSTEPS,
    Check,
    VerificationReport,
    check_clearance,
    fine_substeps,
    interpolate,
    predicted_knots,
    verify,
)

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@cache
def push_left() -> Scene:
    return load_scene(EXAMPLES / "push-left.toml")


def omni(scene: Scene) -> Scene:
    return replace(scene, robot=replace(scene.robot, drive="omni"))


# ---- hand-made plans -------------------------------------------------------------------------


@dataclass(frozen=True)
class Segment:
    """Constant controls held for ``duration`` [s], split into ``steps`` equal intervals."""

    duration: float  # [s]
    steps: int
    v: float = 0.0  # [m/s] forward (vx for omni)
    omega: float = 0.0  # [rad/s] base turn rate
    door_rate: float = 0.0  # [rad/s]
    vy: float = 0.0  # [m/s] lateral, omni only


def exact_step(
    x: float, y: float, th: float, vf: float, vl: float, om: float, dt: float
) -> tuple[float, float, float]:
    """Closed-form motion under constant body velocity (written independently of the verifier)."""
    if om == 0.0:
        c, s = math.cos(th), math.sin(th)
        return x + dt * (c * vf - s * vl), y + dt * (s * vf + c * vl), th
    th1 = th + om * dt
    dsin, dcos = math.sin(th1) - math.sin(th), math.cos(th1) - math.cos(th)
    return x + (dsin * vf + dcos * vl) / om, y + (-dcos * vf + dsin * vl) / om, th1


def euler_step(
    x: float, y: float, th: float, vf: float, vl: float, om: float, dt: float
) -> tuple[float, float, float]:
    c, s = math.cos(th), math.sin(th)
    return x + dt * (c * vf - s * vl), y + dt * (s * vf + c * vl), th + om * dt


def build_plan(
    scene: Scene,
    segments: list[Segment],
    *,
    drive: str = "unicycle",
    start: tuple[float, float, float, float] | None = None,
    step=exact_step,
) -> Plan:
    """Integrate ``segments`` from ``start`` (default: scene start, door closed) into a Plan."""
    if start is None:
        start = (scene.start.x, scene.start.y, scene.start.heading, scene.door.closed_angle)
    x, y, th, door = start
    t = 0.0
    rows = [(t, x, y, th, door)]
    controls: dict[str, list[float]] = {
        k: [] for k in (("v",) if drive == "unicycle" else ("vx", "vy"))
    }
    controls.update(omega_base=[], omega_door=[])
    for seg in segments:
        dt = seg.duration / seg.steps
        for _ in range(seg.steps):
            x, y, th = step(x, y, th, seg.v, seg.vy, seg.omega, dt)
            door += seg.door_rate * dt
            t += dt
            rows.append((t, x, y, th, door))
            if drive == "unicycle":
                controls["v"].append(seg.v)
            else:
                controls["vx"].append(seg.v)
                controls["vy"].append(seg.vy)
            controls["omega_base"].append(seg.omega)
            controls["omega_door"].append(seg.door_rate)
    tt, xx, yy, hh, dd = (np.array(c) for c in zip(*rows, strict=True))
    return Plan(
        scene=scene.name,
        status="solved",
        drive=drive,
        door_type=scene.door_type,
        t=tt,
        x=xx,
        y=yy,
        theta_base=hh,
        theta_door=dd,
        controls={k: np.array(v) for k, v in controls.items()},
    )


def with_states(plan: Plan, **arrays: np.ndarray) -> Plan:
    return replace(plan, **arrays)


def good_plan(scene: Scene) -> Plan:
    """Approach, push the door fully open while circling the hinge behind the panel, drive out.

    During the opening the base stays at RHO from the hinge and DELTA behind the panel, so the
    handle stays in reach and the panel at RHO*sin(DELTA) > radius.
    """
    door = scene.door
    rho, delta = 0.65, math.radians(35.0)  # [m], [rad]
    rate = -0.5  # [rad/s] door and base turn rate (the swing is negative)
    hx, hy = door.hinge
    a0, a1 = door.closed_angle + delta, door.open_angle + delta  # base angle about the hinge
    ax, ay = hx + rho * math.cos(a0), hy + rho * math.sin(a0)
    bx, by = hx + rho * math.cos(a1), hy + rho * math.sin(a1)
    h_arc0, h_arc1 = a0 - math.pi / 2, a1 - math.pi / 2  # heading tangent to the clockwise arc
    sx, sy = scene.start.x, scene.start.y
    d1 = math.atan2(ay - sy, ax - sx)
    d3 = math.atan2(scene.goal.y - by, scene.goal.x - bx)
    turn, speed = 0.5, 0.5  # [rad/s], [m/s]

    def turn_to(h_from: float, h_to: float) -> Segment:
        dur = max(abs(h_to - h_from) / turn, 0.5)
        return Segment(dur, 5, omega=(h_to - h_from) / dur)

    segments = [
        turn_to(scene.start.heading, d1),
        Segment(math.dist((sx, sy), (ax, ay)) / speed, 12, v=speed),
        turn_to(d1, h_arc0),
        Segment(abs(door.swing / rate), 20, v=rho * abs(rate), omega=rate, door_rate=rate),
        turn_to(h_arc1, d3),
        Segment(math.dist((bx, by), (scene.goal.x, scene.goal.y)) / speed, 12, v=speed),
    ]
    return build_plan(scene, segments)


def straight_plan(scene: Scene, v: float = 0.18, duration: float = 20.0, steps: int = 100) -> Plan:
    return build_plan(scene, [Segment(duration, steps, v=v)])


# ---- the report ------------------------------------------------------------------------------


EXPECTED_CHECKS = (
    "time",
    "start_pose",
    "goal",
    "door_opened",
    "door_range",
    "clearance",
    "reach",
    "arm",
    "contact",
    "speed",
    "turn_rate",
    "door_rate",
    "kinematics",
    "side_slip",
    "bounds",
    "doorway",
    "panel_sweep",
    "closer",
)


def test_good_plan_passes_every_check() -> None:
    report = verify(push_left(), good_plan(push_left()))
    assert tuple(c.name for c in report.checks) == EXPECTED_CHECKS
    assert report.ok, report.failure_reason()
    assert report.failure_reason() == ""
    assert report.check("door_opened").worst == pytest.approx(1.0)
    assert report.check("goal").worst < 1e-9
    assert report.check("kinematics").worst < 1e-9
    assert report.check("side_slip").worst < 1e-9
    assert 0.0 < report.check("clearance").worst < 0.1  # tight past the free-edge jamb
    assert report.check("reach").time_s is not None


def test_closed_door_drive_through_hits_the_panel() -> None:  # (a)
    scene = push_left()
    report = verify(scene, straight_plan(scene))
    clearance = report.check("clearance")
    assert not clearance.ok
    assert "door panel" in clearance.detail
    # the base centre crosses the panel line x = 0 at t = 1.8 m / 0.18 m/s = 10 s
    assert clearance.time_s == pytest.approx(10.0, abs=0.3)
    # the centre crosses the panel's mid-plane: the disc is its radius plus half the panel deep
    depth = scene.robot.radius + 0.5 * scene.door.thickness
    assert clearance.worst == pytest.approx(-depth, abs=1e-6)
    assert clearance.limit == -CLEARANCE_TOL
    assert report.check("reach").ok and report.check("reach").worst == 0.0  # door never moves
    assert report.check("goal").ok and report.check("kinematics").ok
    assert not report.ok
    d = report.to_dict()
    assert d["min_clearance_door_m"] == pytest.approx(-depth, abs=1e-6)
    assert d["min_clearance_wall_m"] > 0.0
    assert d["min_clearance_obstacle_m"] is None


def test_stationary_plan_fails_goal_and_door_opened() -> None:  # (b)
    scene = push_left()
    report = verify(scene, build_plan(scene, [Segment(10.0, 20)]))
    goal, opened = report.check("goal"), report.check("door_opened")
    assert not goal.ok and goal.worst == pytest.approx(3.6) and goal.limit == GOAL_TOL
    assert not opened.ok and opened.worst == 0.0
    assert report.failure_reason().startswith("goal: ")
    assert {c.name for c in report.failed} == {"goal", "door_opened"}


def test_speeding_fails_speed() -> None:  # (c)
    scene = push_left()
    report = verify(scene, build_plan(scene, [Segment(1.0, 10, v=0.8)]))
    speed = report.check("speed")
    assert not speed.ok
    assert speed.worst == pytest.approx(0.8)
    assert "exceeds max_speed" in speed.detail
    assert report.check("kinematics").ok and report.check("clearance").ok


def test_omni_speed_is_the_norm_of_the_body_velocity() -> None:
    scene = omni(push_left())
    plan = build_plan(scene, [Segment(1.0, 10, v=0.5, vy=0.5, omega=0.5)], drive="omni")
    report = verify(scene, plan)
    assert not report.check("speed").ok
    assert report.check("speed").worst == pytest.approx(math.sqrt(0.5))
    assert report.check("kinematics").ok  # the exact omni arc, lateral velocity included
    assert report.check("side_slip").ok and report.check("side_slip").worst == 0.0


def test_rate_limits() -> None:
    scene = push_left()
    fast_turn = verify(scene, build_plan(scene, [Segment(1.0, 10, omega=1.5)]))
    assert not fast_turn.check("turn_rate").ok
    fast_door = verify(scene, build_plan(scene, [Segment(1.0, 10, door_rate=-0.7)]))
    assert not fast_door.check("door_rate").ok
    at_limit = verify(scene, build_plan(scene, [Segment(1.0, 10, omega=1.0, door_rate=-0.6)]))
    assert at_limit.check("turn_rate").ok and at_limit.check("door_rate").ok


def test_knots_off_the_controls_fail_kinematics() -> None:  # (d)
    scene = push_left()
    plan = straight_plan(scene)
    x = plan.x.copy()
    x[30:] += 0.1
    report = verify(scene, with_states(plan, x=x))
    kin = report.check("kinematics")
    assert not kin.ok
    assert kin.worst == pytest.approx(0.1)
    assert "knot 30" in kin.detail
    assert kin.time_s == pytest.approx(plan.t[29])
    assert report.to_dict()["max_kinematic_defect_m"] == pytest.approx(0.1)

    th = plan.theta_base.copy()
    th[40:] += 0.01
    heading = verify(scene, with_states(plan, theta_base=th)).check("kinematics")
    assert not heading.ok and "heading" in heading.detail

    door = plan.theta_door.copy()
    door[40:] -= 0.01
    door_kin = verify(scene, with_states(plan, theta_door=door)).check("kinematics")
    assert not door_kin.ok and "door angle" in door_kin.detail


def test_drive_mismatch_fails_kinematics() -> None:
    scene = push_left()
    plan = build_plan(scene, [Segment(1.0, 10, v=0.2, vy=0.2)], drive="omni")
    kin = verify(scene, plan).check("kinematics")
    assert not kin.ok and "drive" in kin.detail


def test_euler_turning_plan_slips_sideways() -> None:  # (e)
    scene = push_left()
    turning = [Segment(6.0, 30, v=0.5, omega=1.0)]  # dt = 0.2 s, 0.2 rad per interval
    euler = verify(scene, build_plan(scene, turning, step=euler_step)).check("side_slip")
    exact = verify(scene, build_plan(scene, turning)).check("side_slip")
    # Euler chord: v*dt along theta_k, i.e. sin(omega*dt/2) * v*dt off the mean heading
    assert not euler.ok
    assert euler.worst == pytest.approx(math.sin(0.1) * 0.1, rel=1e-6)
    assert exact.ok and exact.worst < 1e-12


def test_door_moved_from_afar_fails_reach() -> None:  # (f)
    scene = push_left()
    hx, hy = scene.door.handle(scene.door.closed_angle)
    start = (hx - 3.0, hy, 0.0, scene.door.closed_angle)  # 3 m from the handle
    plan = build_plan(scene, [Segment(2.0, 10, door_rate=-0.5)], start=start)
    reach = verify(scene, plan).check("reach")
    assert not reach.ok
    assert reach.worst >= 3.0 - scene.robot.r_max - 1e-9
    assert "handle" in reach.detail and reach.unit == "m"


def test_door_creeping_in_tiny_steps_out_of_reach_fails_reach() -> None:
    # 1 deg of door motion, 3 m from the handle, in knot steps (0.9 urad) and a door rate (0)
    # that each stay below the moving threshold: only the total gives it away
    scene = push_left()
    hx, hy = scene.door.handle(scene.door.closed_angle)
    start = (hx - 3.0, hy, 0.0, scene.door.closed_angle)
    plan = build_plan(scene, [Segment(10.0, 20000)], start=start)
    creep = with_states(plan, theta_door=plan.theta_door - 0.9e-6 * np.arange(20001))
    reach = verify(scene, creep).check("reach")
    assert not reach.ok and "out of reach" in reach.detail


def test_knots_moving_faster_than_the_limits_fail_rates() -> None:
    # controls all zero, knots drifting by just under the kinematic tolerance each interval
    scene = push_left()
    plan = build_plan(scene, [Segment(1.0, 1000)])
    k = np.arange(len(plan.t))
    drift = 0.004 * k  # [m] 4 mm per 1 ms interval = 4 m/s
    report = verify(
        scene, with_states(plan, x=plan.x + drift, theta_door=plan.theta_door - 0.9e-3 * k)
    )  # 0.9 rad/s
    assert report.check("kinematics").ok  # each defect alone is within tolerance ...
    assert not report.check("speed").ok  # ... but the knots move faster than max_speed
    assert report.check("speed").worst == pytest.approx(4.0 - 0.01, rel=1e-6)  # less 10 um
    assert not report.check("door_rate").ok


def test_going_around_the_wall_fails_doorway() -> None:
    scene = replace(push_left(), bounds=None)
    beyond = replace(scene, start=replace(scene.start, y=7.0), goal=replace(scene.goal, y=7.0))
    plan = straight_plan(beyond)  # crosses the wall's line 7.5 m from the hinge
    check = verify(beyond, plan).check("doorway")
    assert not check.ok and "around the wall" in check.detail
    assert check.worst == pytest.approx(7.5 - scene.door.width, abs=1e-6)
    assert verify(push_left(), good_plan(push_left())).check("doorway").ok


def test_panel_sweeping_through_an_obstacle_fails_panel_sweep() -> None:
    scene = replace(push_left(), obstacles=(Obstacle((0.5, -0.3), 0.1),))
    check = verify(scene, good_plan(scene)).check("panel_sweep")
    assert not check.ok and "obstacles[0]" in check.detail


def test_door_moved_within_reach_passes_reach() -> None:
    scene = push_left()
    start = (-0.6, 0.0, 0.0, scene.door.closed_angle)
    plan = build_plan(scene, [Segment(1.0, 10, door_rate=-math.radians(10.0))], start=start)
    reach = verify(scene, plan).check("reach")
    assert reach.ok and reach.worst == 0.0


def test_time_start_door_range_and_bounds_failures() -> None:
    scene = push_left()
    plan = straight_plan(scene)
    t = plan.t.copy()
    t[5] = t[4]
    assert not verify(scene, with_states(plan, t=t)).check("time").ok
    assert not verify(scene, with_states(plan, t=plan.t + 0.5)).check("time").ok

    x = plan.x + 0.01  # the knots still follow the controls, but start off the start pose
    start = verify(scene, with_states(plan, x=x)).check("start_pose")
    assert not start.ok and start.worst == pytest.approx(0.01)
    turned = verify(scene, with_states(plan, theta_base=plan.theta_base + 2 * math.pi))
    assert turned.check("start_pose").ok  # heading compared modulo 2 pi

    overshoot = build_plan(scene, [Segment(4.0, 20, door_rate=-0.5)])  # 2 rad > the 1.57 swing
    door_range = verify(scene, overshoot).check("door_range")
    assert not door_range.ok
    assert door_range.worst == pytest.approx(2.0 - math.pi / 2)

    backwards = build_plan(scene, [Segment(4.0, 20, v=-0.3)])  # to x = -3.0 < -2.5
    bounds = verify(scene, backwards).check("bounds")
    # the whole disc is kept in the box: its centre 0.5 m out, its rim a radius more
    assert not bounds.ok and bounds.worst == pytest.approx(0.5 + scene.robot.radius)
    assert verify(replace(scene, bounds=None), backwards).check("bounds").ok


def test_obstacles_are_checked() -> None:
    scene = push_left()
    scene = replace(scene, obstacles=(Obstacle(center=(-1.0, 0.0), radius=0.2),))
    clearance = verify(scene, build_plan(scene, [Segment(2.0, 20, v=0.6)])).check("clearance")
    assert not clearance.ok and "obstacles[0]" in clearance.detail


def test_nan_fails_and_still_serialises() -> None:  # (h), with a broken plan
    scene = push_left()
    plan = straight_plan(scene)
    x = plan.x.copy()
    x[7] = np.nan
    report = verify(scene, with_states(plan, x=x))
    assert not report.ok
    failed = {c.name for c in report.failed}
    assert {"clearance", "kinematics", "side_slip"} <= failed
    json.dumps(report.to_dict(), allow_nan=False)


def test_to_dict_is_json(tmp_path: Path) -> None:  # (h)
    scene = push_left()
    for plan in (good_plan(scene), straight_plan(scene)):
        report = verify(scene, plan)
        d = report.to_dict()
        text = json.dumps(d, allow_nan=False)
        back = json.loads(text)
        assert back["ok"] is report.ok
        for key in (
            "min_clearance_m",
            "min_clearance_door_m",
            "min_clearance_wall_m",
            "min_clearance_obstacle_m",
            "max_reach_violation_m",
            "goal_distance_m",
            "max_side_slip_m",
            "max_kinematic_defect_m",
            "final_door_fraction",
        ):
            assert key in back
        assert set(back["checks"]) == set(EXPECTED_CHECKS)
        assert set(back["checks"]["clearance"]) == {
            "ok",
            "worst",
            "limit",
            "unit",
            "time_s",
            "detail",
        }
    plan = good_plan(scene)
    plan.verification = verify(scene, plan).to_dict()
    json.dumps(plan.to_json_dict(), allow_nan=False)


def test_report_types() -> None:
    report = verify(push_left(), good_plan(push_left()))
    assert isinstance(report, VerificationReport)
    assert all(isinstance(c, Check) and isinstance(c.worst, float) for c in report.checks)
    with pytest.raises(KeyError):
        report.check("nonsense")


def test_malformed_plan_is_refused() -> None:
    plan = straight_plan(push_left())
    # the Plan record itself refuses arrays of inconsistent length
    with pytest.raises(PlanFileError, match="theta_door"):
        with_states(plan, theta_door=plan.theta_door[:-1])
    with pytest.raises(ValueError, match="substeps"):
        interpolate(plan, 0)


# ---- properties ------------------------------------------------------------------------------

turn_rates = st.one_of(st.just(0.0), st.floats(0.01, 1.5), st.floats(-1.5, -0.01))
speeds = st.floats(-0.8, 0.8)


@settings(max_examples=60, deadline=None)
@given(
    drive=st.sampled_from(["unicycle", "omni"]),
    heading=st.floats(-10.0, 10.0),
    v=speeds,
    vy=speeds,
    omega=turn_rates,
    door_rate=st.floats(-0.6, 0.6),
    dt=st.floats(0.01, 1.0),
    coarse_steps=st.integers(1, 4),
    substeps=st.integers(1, 12),
)
def test_interpolate_reproduces_exactly_integrated_knots(
    drive: str,
    heading: float,
    v: float,
    vy: float,
    omega: float,
    door_rate: float,
    dt: float,
    coarse_steps: int,
    substeps: int,
) -> None:  # (g)
    scene = push_left()
    vy = vy if drive == "omni" else 0.0
    start = (0.3, -0.7, heading, 1.0)
    n_fine = coarse_steps * substeps
    fine = build_plan(
        scene, [Segment(dt * n_fine, n_fine, v, omega, door_rate, vy)], drive=drive, start=start
    )
    coarse = build_plan(
        scene,
        [Segment(dt * n_fine, coarse_steps, v, omega, door_rate, vy)],
        drive=drive,
        start=start,
    )
    got = interpolate(coarse, substeps)
    want = (fine.t, fine.x, fine.y, fine.theta_base, fine.theta_door)
    for g, w in zip(got, want, strict=True):
        assert g.shape == w.shape
        np.testing.assert_allclose(g, w, rtol=0.0, atol=1e-9)
    for g, w in zip(
        predicted_knots(coarse),
        (coarse.x, coarse.y, coarse.theta_base, coarse.theta_door),
        strict=True,
    ):
        np.testing.assert_allclose(g, w[1:], rtol=0.0, atol=1e-9)


def rotated(plan: Plan, angle: float, shift: tuple[float, float]) -> Plan:
    c, s = math.cos(angle), math.sin(angle)
    return replace(
        plan,
        x=c * plan.x - s * plan.y + shift[0],
        y=s * plan.x + c * plan.y + shift[1],
        theta_base=plan.theta_base + angle,
        theta_door=plan.theta_door + angle,
    )


def random_plan(scene: Scene, seed: int) -> Plan:
    """Random exactly-integrated controls, some of them over the limits, some plans slipping."""
    rng = np.random.default_rng(seed)
    segments = [
        Segment(
            float(rng.uniform(0.2, 2.0)),
            int(rng.integers(1, 6)),
            v=float(rng.uniform(-0.7, 0.7)),
            omega=float(rng.uniform(-1.2, 1.2)),
            door_rate=float(rng.choice([0.0, rng.uniform(-0.7, 0.7)])),
            vy=float(rng.uniform(-0.5, 0.5)),
        )
        for _ in range(int(rng.integers(1, 8)))
    ]
    drive = scene.robot.drive
    step = euler_step if rng.random() < 0.3 else exact_step
    plan = build_plan(scene, segments, drive=drive, step=step)
    if rng.random() < 0.3:
        plan = with_states(plan, x=plan.x + rng.normal(0.0, 0.01, plan.x.shape))
    return plan


@settings(max_examples=40, deadline=None)
@given(
    angle=st.floats(-math.pi, math.pi),
    sx=st.floats(-5.0, 5.0),
    sy=st.floats(-5.0, 5.0),
    seed=st.integers(0, 2**32 - 1),
    use_omni=st.booleans(),
    hand_made=st.booleans(),
)
def test_checks_are_invariant_under_rigid_motion(
    angle: float, sx: float, sy: float, seed: int, use_omni: bool, hand_made: bool
) -> None:  # (g)
    scene = replace(push_left(), bounds=None)
    if hand_made:
        plan = good_plan(scene)
    else:
        scene = omni(scene) if use_omni else scene
        plan = random_plan(scene, seed)
    before = verify(scene, plan)
    after = verify(scene.transformed(angle, (sx, sy)), rotated(plan, angle, (sx, sy)))
    for a, b in zip(before.checks, after.checks, strict=True):
        assert a.name == b.name
        assert b.worst == pytest.approx(a.worst, abs=1e-6), a.name
        if abs(a.worst - a.limit) > 1e-6:  # away from the threshold the verdict must agree too
            assert a.ok == b.ok, a.name


def test_verify_samples_at_least_min_substeps() -> None:
    """A collision between knots is found even when asked for fewer sub-steps."""
    scene = push_left()
    # knots at x = -1.8 and x = 1.8 only: the collision with the panel happens mid-interval
    plan = build_plan(scene, [Segment(2.0, 1, v=1.8)])
    report = verify(scene, plan, substeps=1)
    assert not report.check("clearance").ok
    assert MIN_SUBSTEPS >= 10


def test_fine_grid_does_not_coarsen_with_long_intervals() -> None:
    """A plan of few, long intervals is sampled at least every MAX_SAMPLE_INTERVAL: a 1 s
    interval at 1 m/s passes a small obstacle between two of its 10 sub-steps (0.1 m apart,
    within the 2 mm tolerance at both), and the 0.02 s grid finds the 4.8 mm overlap."""
    scene = push_left()  # start (-1.8, 0) heading +x, radius 0.3
    scene = replace(scene, obstacles=(Obstacle(center=(-1.75, 0.315), radius=0.02),))
    plan = build_plan(scene, [Segment(1.0, 1, v=1.0)])
    assert fine_substeps(plan) == math.ceil(1.0 / MAX_SAMPLE_INTERVAL) == 50
    assert fine_substeps(plan, 80) == 80
    assert check_clearance(scene, plan, MIN_SUBSTEPS)[0].ok  # the old grid misses it
    clearance = verify(scene, plan).check("clearance")
    assert not clearance.ok and "obstacles[0]" in clearance.detail
    assert clearance.worst == pytest.approx(math.hypot(0.01, 0.315) - 0.32, abs=1e-6)
    assert verify(scene, plan).metrics["fine_substeps"] == 50
    # a plan of the old default's steps (0.2 s) keeps the 10 sub-steps
    assert fine_substeps(straight_plan(scene, steps=100)) == MIN_SUBSTEPS
    # a huge interval or many of them: the grid is capped, not an overflow or a memory blow-up
    huge = replace(plan, t=np.array([0.0, 1e307]))
    assert fine_substeps(huge) == MAX_FINE_SAMPLES
    many = straight_plan(scene, duration=50000.0, steps=5000)  # 10 s intervals: 500 wanted
    assert fine_substeps(many) == MAX_FINE_SAMPLES // 5000 == 200
