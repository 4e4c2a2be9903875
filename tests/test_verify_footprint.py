"""The verifier with footprint robots: the exact polygon (not a disc) in the clearance check,
rigid-motion invariance, the planar arm check, reach from the arm mount, and plans that carry
their robot (refused by the CLI for another robot)."""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from doorway import cli
from doorway.plan import Plan, load_plan, robot_mismatch, save_plan
from doorway.scene import Scene, parse_scene
from doorway.verify import (
    ARM_FACE_MAX_ANGLE_DEG,
    CLEARANCE_TOL,
    check_arm,
    check_clearance,
    check_reach,
    verify,
)
from robot_scenes import H915, RECT


def rect_scene(**robot: Any) -> Scene:
    """A 0.8 x 0.5 m footprint robot at a 1.0 m push door in the wall x = 0."""
    data = tomllib.loads(H915)
    data["robot"] = {
        "drive": "unicycle",
        "footprint": copy.deepcopy(RECT),
        "arm_mount": [0.0, 0.0],
        "arm_radius": 0.05,
        "reach": [0.5, 1.1],
        "max_speed": 0.6,
        "max_turn_rate": 1.0,
        "max_door_rate": 0.6,
        **robot,
    }
    data["door"].update(hinge=[0.0, -0.5], width=1.0, handle_distance=0.9)
    return parse_scene(data)


def held_plan(scene: Scene, poses, door_angles, dt: float = 0.2) -> Plan:
    """A plan through the given base poses (x, y, heading) and door angles, one per knot, with
    the controls that join the knots (straight chords for the unicycle)."""
    p = np.asarray(poses, dtype=float)
    door = np.asarray(door_angles, dtype=float)
    n = len(p) - 1
    t = dt * np.arange(n + 1)
    dx, dy, dth = np.diff(p[:, 0]), np.diff(p[:, 1]), np.diff(p[:, 2])
    mid = p[:-1, 2] + 0.5 * dth
    return Plan(
        scene=scene.name,
        status="solved",
        drive="unicycle",
        door_type=scene.door_type,
        t=t,
        x=p[:, 0],
        y=p[:, 1],
        theta_base=p[:, 2],
        theta_door=door,
        controls={
            "v": (np.cos(mid) * dx + np.sin(mid) * dy) / dt,
            "omega_base": dth / dt,
            "omega_door": np.diff(door) / dt,
        },
        robot=scene.robot.to_dict(),
    )


def as_disc(scene: Scene, radius: float) -> Scene:
    return replace(scene, robot=replace(scene.robot, footprint=None, radius=radius))


# ---- the polygon, not a disc ---------------------------------------------------------------


@pytest.mark.parametrize(
    ("y", "what"),
    [(-1.5, "the wall"), (0.0, "the door panel")],
    ids=["wall", "panel"],
)
def test_a_corner_through_the_wall_or_panel_is_refused_where_the_inscribed_disc_passes(y, what):
    scene = rect_scene()
    shape = scene.robot.shape
    inradius = shape.inradius_at((0.0, 0.0))
    assert inradius == pytest.approx(0.25)
    # the base 0.35 m from the wall line, heading along the wall normal: the front edge pokes
    # 0.05 m through it; turned 30 deg, a corner does. The inscribed disc keeps 0.1 m from the
    # line, less half the wall's (or panel's) thickness from its face.
    half = 0.5 * (scene.wall_thickness if what == "the wall" else scene.door.thickness)
    for heading in (0.0, math.radians(30.0)):
        poses = [(-0.35, y, heading)] * 6
        plan = held_plan(scene, poses, [scene.door.closed_angle] * 6)
        check, _ = check_clearance(scene, plan)
        assert not check.ok
        assert what in check.detail and check.worst < -0.04
        disc, _ = check_clearance(as_disc(scene, inradius), plan)
        assert disc.ok and disc.worst == pytest.approx(0.1 - half, abs=1e-9)


def test_clearance_is_the_polygon_distance_when_apart():
    scene = rect_scene()
    poses = [(-0.6, -1.5, 0.0)] * 4  # front edge 0.2 m from the wall, side-on
    plan = held_plan(scene, poses, [scene.door.closed_angle] * 4)
    half = 0.5 * scene.wall_thickness  # to the wall's face
    check, _ = check_clearance(scene, plan)
    assert check.ok and check.worst == pytest.approx(0.2 - half, abs=1e-9)
    turned = held_plan(scene, [(-0.6, -1.5, math.radians(30))] * 4, [scene.door.closed_angle] * 4)
    corner = 0.4 * math.cos(math.radians(30)) + 0.25 * math.sin(math.radians(30))
    check, _ = check_clearance(scene, turned)
    assert check.worst == pytest.approx(0.6 - corner - half, abs=1e-9)


def transformed_plan(plan: Plan, rotation: float, shift: tuple[float, float]) -> Plan:
    c, s = math.cos(rotation), math.sin(rotation)
    return replace(
        plan,
        x=c * plan.x - s * plan.y + shift[0],
        y=s * plan.x + c * plan.y + shift[1],
        theta_base=plan.theta_base + rotation,
        theta_door=plan.theta_door + rotation,
        controls=dict(plan.controls),  # body-frame controls do not change
    )


@settings(max_examples=25, deadline=None)
@given(
    st.floats(-math.pi, math.pi),
    st.tuples(st.floats(-30.0, 30.0), st.floats(-30.0, 30.0)),
    st.floats(-0.2, 0.2),
)
def test_footprint_clearance_is_invariant_under_a_rigid_motion(rotation, shift, offset):
    """The same plan in the scene moved rigidly has the same clearance (worst and time)."""
    scene = rect_scene()
    k = np.arange(21)
    poses = np.column_stack(
        [-1.2 + 0.045 * k, -0.3 + offset + 0.02 * k, 0.4 * np.sin(0.3 * k)]
    )  # sliding past the hinge jamb, turning
    door = scene.door.closed_angle + scene.door.swing * np.clip((k - 5) / 15, 0, 1)
    plan = held_plan(scene, poses, door)
    check, metrics = check_clearance(scene, plan)
    moved, moved_metrics = check_clearance(
        scene.transformed(rotation, shift), transformed_plan(plan, rotation, shift)
    )
    assert moved.worst == pytest.approx(check.worst, abs=1e-9)
    assert moved.time_s == pytest.approx(check.time_s, abs=1e-9)
    for key in ("min_clearance_door_m", "min_clearance_wall_m"):
        assert moved_metrics[key] == pytest.approx(metrics[key], abs=1e-9)


# ---- the Husky 0.915 m push plan and its arm ------------------------------------------------


@pytest.fixture(scope="module")
def husky915() -> tuple[Scene, Plan]:
    from doorway import plan as make_plan

    scene = parse_scene(tomllib.loads(H915), default_name="husky-push-915")
    return scene, make_plan(scene)


def test_the_husky_915_push_plan_verifies(husky915):
    scene, plan = husky915
    assert plan.status == "solved", plan.message
    report = verify(scene, plan)
    assert report.ok, report.failure_reason()
    assert report.check("arm").worst >= -CLEARANCE_TOL
    assert report.metrics["max_arm_face_angle_deg"] <= ARM_FACE_MAX_ANGLE_DEG
    assert plan.robot == scene.robot.to_dict()


def _moving_knot(plan: Plan) -> int:
    """A knot in the middle of the door's motion (it moves before and after it)."""
    moving = np.flatnonzero(np.abs(np.diff(plan.theta_door)) > 1e-4)
    return int(moving[len(moving) // 2])


def _grip_and_normal(scene: Scene, plan: Plan, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Grip point and the grasped face's normal (toward the start side) at knot k."""
    a = float(plan.theta_door[k])
    hinge = np.asarray(scene.door.hinge)
    e0 = np.array([math.cos(scene.door.closed_angle), math.sin(scene.door.closed_angle)])
    wall_n = np.array([-e0[1], e0[0]])
    start_side = 1.0 if np.dot([scene.start.x, scene.start.y] - hinge, wall_n) > 0 else -1.0
    normal = start_side * np.array([-math.sin(a), math.cos(a)])
    handle = hinge + scene.door.handle_distance * np.array([math.cos(a), math.sin(a)])
    return handle + scene.door.handle_offset * normal, normal


def _base_at_mount(scene: Scene, mount: np.ndarray, heading: float) -> tuple[float, float]:
    mx, my = scene.robot.arm_mount
    c, s = math.cos(heading), math.sin(heading)
    return float(mount[0] - c * mx + s * my), float(mount[1] - s * mx - c * my)


def _with_knot(plan: Plan, k: int, x: float, y: float) -> Plan:
    out = replace(plan, x=plan.x.copy(), y=plan.y.copy(), controls=dict(plan.controls))
    out.x[k], out.y[k] = x, y
    return out


def test_an_arm_through_a_jamb_is_refused_at_its_time(husky915):
    scene, plan = husky915
    k = _moving_knot(plan)
    grip, _ = _grip_and_normal(scene, plan, k)
    jamb = np.asarray(scene.door.hinge) + scene.door.width * np.array(
        [math.cos(scene.door.closed_angle), math.sin(scene.door.closed_angle)]
    )  # the far jamb
    mount = jamb + 0.3 * (jamb - grip) / np.linalg.norm(jamb - grip)  # the arm crosses it
    bad = _with_knot(plan, k, *_base_at_mount(scene, mount, float(plan.theta_base[k])))
    check, _ = check_arm(scene, bad)
    assert not check.ok
    assert "into a jamb" in check.detail and f"t = {check.time_s:.2f} s" in check.detail
    # the deepest sample is next to the moved knot (the slab's depth is not largest at it)
    dt = float(plan.t[k + 1] - plan.t[k])
    assert plan.t[k - 1] - 1e-9 <= check.time_s <= plan.t[k] + dt + 1e-9
    # through the wall's end: deeper than the link radius (the segment's depth in the slab)
    assert check.worst < -scene.robot.arm_radius - 0.01
    assert check_arm(scene, plan)[0].ok


def test_an_arm_lying_along_the_pushed_panel_is_refused_at_its_time(husky915):
    scene, plan = husky915
    assert scene.door_type == "push"
    k = _moving_knot(plan)
    grip, normal = _grip_and_normal(scene, plan, k)
    jambs = [
        np.asarray(scene.door.hinge),
        np.asarray(scene.door.hinge)
        + scene.door.width
        * np.array([math.cos(scene.door.closed_angle), math.sin(scene.door.closed_angle)]),
    ]

    def jamb_gap(m: np.ndarray) -> float:
        d = m - grip
        t = np.clip([np.dot(j - grip, d) / np.dot(d, d) for j in jambs], 0.0, 1.0)
        return min(np.linalg.norm(grip + ti * d - j) for ti, j in zip(t, jambs, strict=True))

    angle = math.radians(80.0)  # > ARM_FACE_MAX_ANGLE_DEG
    candidates = []
    for sign in (1.0, -1.0):
        c, s = math.cos(sign * angle), math.sin(sign * angle)
        d = np.array([c * normal[0] - s * normal[1], s * normal[0] + c * normal[1]])
        candidates.append(grip + 0.8 * d)
    mount = max(candidates, key=jamb_gap)  # the side that keeps the arm off the jambs
    assert jamb_gap(mount) > scene.robot.arm_radius + 0.01
    bad = _with_knot(plan, k, *_base_at_mount(scene, mount, float(plan.theta_base[k])))
    check, metrics = check_arm(scene, bad)
    assert not check.ok
    assert "from the contacted face's normal" in check.detail
    assert f"t = {plan.t[k]:.2f} s" in check.detail
    assert metrics["max_arm_face_angle_deg"] == pytest.approx(80.0, abs=1e-6)


def _segment_point_distance(a: np.ndarray, b: np.ndarray, q: np.ndarray) -> float:
    d = b - a
    t = float(np.clip(np.dot(q - a, d) / np.dot(d, d), 0.0, 1.0))
    return float(np.linalg.norm(a + t * d - q))


def _segments_distance(a, b, c, d) -> float:
    """Distance between segments [a, b] and [c, d] (0 if they cross)."""

    def orient(p, q, r) -> float:
        return float((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]))

    if orient(a, b, c) * orient(a, b, d) < 0 and orient(c, d, a) * orient(c, d, b) < 0:
        return 0.0
    return min(
        _segment_point_distance(a, b, c),
        _segment_point_distance(a, b, d),
        _segment_point_distance(c, d, a),
        _segment_point_distance(c, d, b),
    )


@pytest.fixture(scope="module")
def husky915_mirror() -> tuple[Scene, Plan]:
    """The same push with the hinge on the other side (the UR10 is not mirror-symmetric)."""
    from doorway import plan as make_plan

    data = tomllib.loads(H915)
    data["door"].update(hinge=[0.0, 0.4575], closed_angle_deg=-90.0, open_angle_deg=90.0)
    scene = parse_scene(data, default_name="husky-push-915-mirror")
    return scene, make_plan(scene)


def test_a_wrist_beside_the_hand_in_the_latch_side_wall_is_refused(husky915, husky915_mirror):
    """The UR10 holds its wrist-1 link up to 0.19 m left of the line grip -> mount: an arm
    whose line clears the walls and whose angle is allowed can still put that link in the wall
    beside the latch (seed 1 scenes 0030, 0079 and 0085 of bench --simulate). A knot moved
    there is refused, naming the wrist; the planned arms keep it clear."""
    scenes = (husky915, husky915_mirror)
    found = None
    for scene, plan in scenes:
        found = _wrist_into(scene, plan)
        if found:
            break
    assert found is not None, "no knot of either plan lets the wrist reach a wall"
    k, mount = found
    bad = _with_knot(plan, k, *_base_at_mount(scene, mount, float(plan.theta_base[k])))
    check, metrics = check_arm(scene, bad)
    assert not check.ok
    assert "wrist 1" in check.detail and "into the wall" in check.detail
    assert metrics["min_wrist_clearance_m"] < -0.02 + CLEARANCE_TOL
    for scene, plan in scenes:
        ok, good = check_arm(scene, plan)
        assert ok.ok and good["min_wrist_clearance_m"] >= -CLEARANCE_TOL


def _wrist_into(scene: Scene, plan: Plan) -> tuple[int, np.ndarray] | None:
    """A knot of the door's motion and an arm mount 0.9 m from the grip, within 72 deg of the
    face normal (the verifier allows 75), whose line (wrist -> mount) keeps 3 cm more than the
    link radius off both walls, but whose wrist-1 disc (0.06 m, 0.25 m back and 0.12 m left of
    the grip) lies 2 cm deep in a wall, 10 cm off the panel (this test's own geometry)."""
    hinge = np.asarray(scene.door.hinge)
    e0 = np.array([math.cos(scene.door.closed_angle), math.sin(scene.door.closed_angle)])
    latch = hinge + scene.door.width * e0
    walls = [(latch, latch + 5.0 * e0), (hinge - 5.0 * e0, hinge)]  # mid-lines from the jambs
    half = 0.5 * scene.wall_thickness
    moving = np.flatnonzero(np.abs(np.diff(plan.theta_door)) > 1e-4)
    for k in moving[1:-1]:
        grip, normal = _grip_and_normal(scene, plan, int(k))
        a = float(plan.theta_door[k])
        panel = (hinge, hinge + scene.door.width * np.array([math.cos(a), math.sin(a)]))
        for deg in np.linspace(-72.0, 72.0, 37):
            c, s_ = math.cos(math.radians(deg)), math.sin(math.radians(deg))
            u = np.array([c * normal[0] - s_ * normal[1], s_ * normal[0] + c * normal[1]])
            mount = grip + 0.9 * u
            wrist = grip + 0.25 * u + 0.12 * np.array([-u[1], u[0]])
            line_gap = min(_segments_distance(grip + 0.2 * u, mount, *w) for w in walls) - half
            wall_gap = min(_segment_point_distance(*w, wrist) for w in walls) - half
            panel_gap = _segment_point_distance(*panel, wrist) - 0.5 * scene.door.thickness
            if line_gap > scene.robot.arm_radius + 0.03 and wall_gap < 0.04 and panel_gap > 0.1:
                return int(k), mount
    return None


# ---- reach from the arm mount --------------------------------------------------------------


@pytest.mark.parametrize("facing", [True, False], ids=["mount-near", "mount-far"])
def test_reach_is_measured_from_the_arm_mount(facing):
    """The mount 0.35 m ahead of the centre. Facing the handle: mount 0.8 m from it (in reach
    [0.5, 1.1]), centre 1.15 m (out): passes. Facing away: mount 1.15 m, centre 0.8 m: fails."""
    scene = rect_scene(arm_mount=[0.35, 0.0])
    door = scene.door
    angles = door.closed_angle + np.linspace(0.0, 0.03, 6) * math.copysign(1.0, door.swing)
    handle = np.array(door.handle(float(angles[0])))
    heading = 0.0 if facing else math.pi
    centre_dist = 1.15 if facing else 0.8
    base = handle - np.array([centre_dist, 0.0])  # on the start side (x < 0), facing +x or -x
    plan = held_plan(scene, [(base[0], base[1], heading)] * 6, angles)
    check, _ = check_reach(scene, plan)
    assert check.ok is facing, check.detail
    assert "arm mount" in check.detail
    centred = replace(scene, robot=replace(scene.robot, arm_mount=(0.0, 0.0)))
    assert check_reach(centred, plan)[0].ok is (not facing)


# ---- plans carry their robot ---------------------------------------------------------------


def test_a_plan_with_its_robot_round_trips_and_a_changed_footprint_is_detected(tmp_path):
    scene = rect_scene()
    plan = held_plan(scene, [(-1.0, 0.0, 0.0)] * 4, [scene.door.closed_angle] * 4)
    path = tmp_path / "plan.json"
    save_plan(plan, path)
    loaded = load_plan(path)
    assert loaded.robot == scene.robot.to_dict()
    assert robot_mismatch(loaded, scene.robot.to_dict()) == ""
    wider = [[x, 1.2 * y] for x, y in RECT]
    other = rect_scene(footprint=wider)
    why = robot_mismatch(loaded, other.robot.to_dict())
    assert "footprint" in why
    assert robot_mismatch(loaded, as_disc(scene, 0.3).robot.to_dict()) != ""
    moved = rect_scene(arm_mount=[0.1, 0.0])
    assert "arm_mount" in robot_mismatch(loaded, moved.robot.to_dict())


@pytest.fixture()
def other_robot_files(husky915, tmp_path: Path) -> tuple[Path, Path, Path]:
    """The h915 scene, its plan, and the same plan claiming a wider footprint."""
    _, plan = husky915
    scene_path = tmp_path / "h915.toml"
    scene_path.write_text(H915, encoding="utf-8")
    good, bad = tmp_path / "plan.json", tmp_path / "other-robot.json"
    save_plan(plan, good)
    robot = copy.deepcopy(plan.robot)
    robot["footprint"] = [[x, 1.1 * y] for x, y in robot["footprint"]]
    save_plan(replace(plan, robot=robot), bad)
    return scene_path, good, bad


def test_cli_verify_exits_2_on_a_plan_for_another_robot(other_robot_files, capsys):
    scene_path, good, bad = other_robot_files
    assert cli.main(["verify", str(scene_path), str(good)]) == 0
    capsys.readouterr()
    assert cli.main(["verify", str(scene_path), str(bad)]) == 2
    _, err = capsys.readouterr()
    assert "another robot" in err and "footprint" in err and str(bad) in err
    assert len(err.strip().splitlines()) == 1


def test_cli_simulate_exits_2_on_a_plan_for_another_robot(other_robot_files, capsys, tmp_path):
    pytest.importorskip("mujoco")
    pytest.importorskip("pink")
    scene_path, _, bad = other_robot_files
    out_dir = tmp_path / "run"
    code = cli.main(
        ["simulate", str(scene_path), "--plan", str(bad), "--no-video", "-o", str(out_dir)]
    )
    _, err = capsys.readouterr()
    assert code == 2
    assert "another robot" in err and "footprint" in err
    # refused before anything ran (the output folder may exist: it is checked for writing first)
    assert not out_dir.exists() or not any(out_dir.iterdir())


@pytest.mark.parametrize("offset", [0.0, 0.2], ids=["under-centre", "under-side"])
def test_a_small_obstacle_under_the_footprint_is_refused_with_its_depth(offset):
    """A disc obstacle whose centre lies inside the polygon overlaps it by the centre's depth in
    the polygon plus the radius; a zero-length segment has no normal to separate along (the
    verifier used to read its zero axis as a separating one, depth 0, and passed a 1 mm post
    under the base)."""
    from doorway.scene import Obstacle

    radius = 0.001  # [m] thinner than CLEARANCE_TOL
    scene = replace(rect_scene(), obstacles=(Obstacle((-1.5, -1.0), radius),))
    plan = held_plan(scene, [(-1.5, -1.0 + offset, 0.0)] * 4, [scene.door.closed_angle] * 4)
    check, metrics = check_clearance(scene, plan)
    depth = 0.25 - offset  # [m] centre to the long side
    assert not check.ok and "obstacles[0]" in check.detail
    assert check.worst == pytest.approx(-(depth + radius), abs=1e-9)
    assert metrics["min_clearance_obstacle_m"] == pytest.approx(-(depth + radius), abs=1e-9)


def test_a_robot_number_beyond_any_float_is_a_mismatch_not_a_crash():
    # fuzz case: robot.max_speed = -10**28 (an integer too large for a float) in a plan file
    scene = rect_scene()
    plan = held_plan(scene, [(-1.0, 0.0, 0.0)] * 4, [scene.door.closed_angle] * 4)
    plan.robot = {**scene.robot.to_dict(), "max_speed": -(10**400)}
    why = robot_mismatch(plan, scene.robot.to_dict())
    assert "max_speed" in why and len(why) < 200


def test_bounds_hold_the_husky_polygon_not_its_centre(husky915):
    """A box the plan's base centre never leaves but its 990 x 670 mm polygon does is refused,
    by the corner's excursion; a box that holds the polygon passes. (Until 2026-12-17 the
    bounds check held the centre alone.)"""
    from doorway.verify import check_bounds

    scene, plan = husky915
    ys = np.asarray(plan.y)
    y_hi = float(ys.max()) + 0.2  # the centre stays 0.2 m inside; the Husky is 0.335 m wide
    tight = replace(scene, bounds=((-10.0, 10.0), (-10.0, y_hi)))
    check, metrics = check_bounds(tight, plan)
    assert not check.ok and "leaves the bounds" in check.detail
    assert 0.1 < metrics["max_bounds_violation_m"] < 0.5
    wide = replace(scene, bounds=((-10.0, 10.0), (-10.0, y_hi + 0.5)))
    assert check_bounds(wide, plan)[0].ok
