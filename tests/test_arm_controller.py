"""Pink IK of the Husky + UR10: the wall barrier's Jacobian, and reaching a handle."""

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
pytest.importorskip("pink")

from doorway.arm_controller import ArmController, ArmSettings  # noqa: E402
from doorway.benchmark import FamilySettings, generate_scenes  # noqa: E402
from doorway.cli import example_scenes  # noqa: E402
from doorway.scene import load_scene  # noqa: E402
from doorway.world import World  # noqa: E402

PUSH = example_scenes()[0].parent / "husky" / "husky-push.toml"


def test_wall_barrier_jacobian_matches_finite_differences():
    scene = load_scene(PUSH)
    arm = ArmController(scene, 0.02)
    rng = np.random.default_rng(1)
    door = scene.door.closed_angle + 0.4 * scene.door.swing
    arm.walls.set_door_angle(door)
    for _ in range(5):
        q = arm.q.copy()
        q[:3] = (-0.8 + rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(-1, 1))
        q[3:] += rng.uniform(-0.5, 0.5, 6)
        arm.configuration.update(q)
        J = arm.walls.compute_jacobian(arm.configuration)
        h0 = arm.walls.compute_barrier(arm.configuration)
        dq = rng.normal(size=arm.model.nv) * 1e-6
        arm.configuration.update(pin.integrate(arm.model, q, dq))
        h1 = arm.walls.compute_barrier(arm.configuration)
        np.testing.assert_allclose(h1 - h0, J @ dq, atol=1e-9)


def _box_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray, thickness: float) -> float:
    """Planar distance of ``p`` to the wall box [a, b] ``thickness`` thick, from its four edges
    (0 inside): an independent account of the world's wall geometry."""
    e = (b - a) / np.linalg.norm(b - a)
    n = np.array([-e[1], e[0]]) * 0.5 * thickness
    corners = [a - n, b - n, b + n, a + n]
    rel = [(c, corners[(i + 1) % 4]) for i, c in enumerate(corners)]
    side = [(q - c)[0] * (p - c)[1] - (q - c)[1] * (p - c)[0] for c, q in rel]
    if all(v >= 0.0 for v in side) or all(v <= 0.0 for v in side):
        return 0.0
    out = []
    for c, q in rel:
        s = np.clip(np.dot(p - c, q - c) / np.dot(q - c, q - c), 0.0, 1.0)
        out.append(np.linalg.norm(p - (c + s * (q - c))))
    return float(min(out))


def test_wall_barrier_sees_the_walls_as_the_worlds_boxes_flat_at_the_jambs():
    """Arm points in the doorway, in front of a jamb's end face, are as far from the wall as
    from the world's box. The barrier used to round each wall's end into a capsule that stood
    half a wall's thickness (5 cm) into the doorway: seed 1 scene-0063 of bench --simulate held
    its upper arm 11 cm from the jamb face, the IK thought 6 cm and then no distance at all,
    its QP had no solution, the arm stopped and its wrist touched the panel."""
    scene = load_scene(PUSH)
    arm = ArmController(scene, 0.02)
    walls = arm.walls
    door = scene.door.closed_angle + 0.5 * scene.door.swing
    walls.set_door_angle(door)
    hinge = np.array(scene.door.hinge)
    free_edge = hinge + scene.door.width * np.array([np.cos(door), np.sin(door)])
    rng = np.random.default_rng(3)
    in_front = 0
    for _ in range(40):
        q = arm.q.copy()
        q[:3] = (rng.uniform(-0.9, -0.3), rng.uniform(-0.4, 0.4), rng.uniform(-0.6, 0.6))
        q[3:] += rng.uniform(-0.8, 0.8, 6)
        arm.configuration.update(q)
        h, _, pts, *_ = walls._closest(arm.configuration)
        for i, p in enumerate(pts[:, :2]):
            boxes = [_box_distance(p, np.array(a), np.array(b), scene.wall_thickness)
                     for a, b in scene.wall_segments]  # fmt: skip
            panel = np.inf  # the panel stays a capsule round its mid-plane
            if walls.use_panel[i]:
                s = np.clip(np.dot(p - hinge, free_edge - hinge) / scene.door.width**2, 0, 1)
                panel = np.linalg.norm(p - hinge - s * (free_edge - hinge))
                panel -= walls.panel_half_thickness
            got = h[i] + walls.radii[i] + walls.margins[i]
            if min(boxes) == 0.0 and min(boxes) <= panel:  # the point is in a wall: pushed out
                assert -0.5 * scene.wall_thickness - 1e-9 <= got < 0.0
                continue
            assert got == pytest.approx(min(min(boxes), panel), abs=1e-9)
            if panel < min(boxes):
                continue
            j = int(np.argmin(boxes))
            a, b = (np.array(v) for v in scene.wall_segments[j])
            along = np.dot(p - a, b - a) / np.linalg.norm(b - a)
            if along < -0.02 or along > np.linalg.norm(b - a) + 0.02:
                in_front += 1  # past the wall's end, where the capsule differed by cm
        J = walls.compute_jacobian(arm.configuration)
        dq = rng.normal(size=arm.model.nv) * 1e-6
        h0 = h.copy()
        arm.configuration.update(pin.integrate(arm.model, q, dq))
        np.testing.assert_allclose(walls.compute_barrier(arm.configuration) - h0, J @ dq, atol=1e-9)
    assert in_front >= 20


def test_wall_barrier_gives_way_to_the_panel_and_the_base_as_their_finite_differences():
    """The QP's bound is gain h + dh/dt of the motion the IK does not command: the panel
    turning at ``door_rate`` and the base moving at ``base_velocity``; each share is the finite
    difference of h over that motion alone (the old barrier had gain h only, and let a released
    door coast into the gripper). Rows the arm's joints cannot change keep gain h."""
    scene = load_scene(PUSH)
    arm = ArmController(scene, 0.02)
    walls = arm.walls
    walls.use_panel[:] = True  # every point, the hand's too (as after a release)
    rng = np.random.default_rng(2)
    eps = 1e-6
    on_panel = fixed = 0
    for _ in range(8):
        door = scene.door.closed_angle + rng.uniform(0.1, 0.5) * scene.door.swing
        q = arm.q.copy()
        q[:3] = (-0.5 + rng.uniform(-0.2, 0.2), rng.uniform(-0.3, 0.3), rng.uniform(-0.5, 0.5))
        q[3:] += rng.uniform(-0.5, 0.5, 6)
        rate, vb = rng.uniform(-0.6, 0.6), rng.uniform(-0.5, 0.5, 3)
        arm.configuration.update(q)
        walls.set_door_angle(door)
        walls.set_motion(rate, vb)
        _, bound = walls.compute_qp_inequalities(arm.configuration, 0.02)
        J = walls.compute_jacobian(arm.configuration)
        h0 = walls.compute_barrier(arm.configuration).copy()
        walls.set_door_angle(door + rate * eps)  # the panel alone moves for eps seconds
        dh_panel = (walls.compute_barrier(arm.configuration) - h0) / eps
        walls.set_door_angle(door)
        dq = np.zeros(arm.model.nv)
        dq[:3] = vb * eps  # the base alone moves (its joints are world x, y, yaw)
        arm.configuration.update(pin.integrate(arm.model, q, dq))
        dh_base = (walls.compute_barrier(arm.configuration) - h0) / eps
        reachable = np.linalg.norm(J[:, 3:], axis=1) > 1e-9
        expected = walls.gain * h0 + np.where(reachable, dh_panel + dh_base, 0.0)
        np.testing.assert_allclose(bound, expected, atol=1e-5)
        on_panel += int(np.sum(reachable & (np.abs(dh_panel) > 1e-3)))
        fixed += int(np.sum(~reachable))
        walls.set_motion(0.0, np.zeros(3))
        arm.configuration.update(q)
        _, still = walls.compute_qp_inequalities(arm.configuration, 0.02)
        np.testing.assert_allclose(still, walls.gain * h0, atol=1e-12)
    assert on_panel >= 10  # the panel's share was exercised, not only the walls'
    assert fixed > 0  # and the shoulder's points on the pan axis


def test_ik_puts_the_grip_point_on_the_handle():
    scene = load_scene(PUSH)
    world = World(scene)
    arm = ArmController(scene, 0.02)
    p, R = world.handle_pose(scene.door.closed_angle)
    arm.set_ee_target(p, R)
    base = (p[0] - 0.85, p[1], 0.0)  # base 0.85 m in front of the handle
    for _ in range(150):
        step = arm.step(base, scene.door.closed_angle)
        assert step.ok
    grip, rot = arm.grip_pose()
    assert np.linalg.norm(grip - p) < 2e-3
    assert np.linalg.norm(rot - R) < 0.05
    assert np.all(np.abs(arm.q[:3] - base) < 1e-9)  # the IK never moves the base


# A random-family push (bench --simulate seed 0, scene 40): the Husky preset at the knot where
# the plan starts moving the door, the handle behind its left shoulder, 0.77 m from the hinge.
_BEHIND = """
name = "handle-behind"
[robot]
preset = "husky-ur10"
[door]
hinge = [-0.7989906102628122, 0.3329218697678144]
closed_angle_deg = 16.63472604990241
open_angle_deg = -96.1494941231449
width = 0.8508961452578192
handle_distance = 0.7741772193609381
[start]
pose = [-0.7509552295723624, 3.4300188917743553, 49.78878961586398]
[goal]
pose = [-2.5, -1.0, 0.0]
"""
_BEHIND_POSE = (-0.7367, 1.4946, 1.8224)


@pytest.mark.parametrize("held_to_branch", [True, False])
def test_ik_reaches_on_the_branch_of_the_reach_band(tmp_path, held_to_branch):
    """From the stowed posture to a handle behind the shoulder: held to the reach band's branch,
    the IK grasps with the upper arm raised (as the planner's band assumes). Without it (the
    code before: weak posture, no shoulder-lift range) it ends with the upper arm lowered level
    with the shoulder (lift about -3.1 rad), which folded the elbow into the panel in physics."""
    from doorway.arm_controller import ArmSettings
    from doorway.manipulator import STOWED

    path = tmp_path / "s.toml"
    path.write_text(_BEHIND)
    scene = load_scene(path)
    world = World(scene)
    settings = (
        ArmSettings()
        if held_to_branch
        else ArmSettings(branch_cost=0.02, shoulder_lift_range=(-7.0, 7.0))
    )
    arm = ArmController(scene, 0.04, settings, world.robot, q_arm=STOWED)
    p, R = world.handle_pose(scene.door.closed_angle)
    arm.set_ee_target(p, R)
    for _ in range(200):
        arm.step(_BEHIND_POSE, scene.door.closed_angle)
    grip, _ = arm.grip_pose()
    lift = arm.q[4]
    if held_to_branch:
        assert np.linalg.norm(grip - p) < 5e-3
        ref = arm._reach_posture(arm.q)
        assert np.all(np.abs(arm.q[3:6] - ref[:3]) < 0.35)
        assert lift > -2.0  # upper arm well above level
    else:
        assert lift < -2.9  # the other branch: the upper arm level towards the gripper


def test_self_collision_barrier_matches_finite_differences_and_pinks():
    """The arm-versus-base barrier's rows against its values' finite differences, and its
    values and rows against Pink's own SelfCollisionBarrier (the same pairs, any order)."""
    from pink.barriers import SelfCollisionBarrier

    scene = load_scene(PUSH)
    arm = ArmController(scene, 0.02)
    ours = arm.self_collision
    pinks = SelfCollisionBarrier(n_collision_pairs=ours.dim, d_min=ours.d_min)
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(30):
        q = arm.q.copy()
        q[3:] += rng.uniform(-1.2, 1.2, 6)
        arm.configuration.update(q)
        h0 = ours.compute_barrier(arm.configuration)
        J = ours.compute_jacobian(arm.configuration)
        theirs_h = pinks.compute_barrier(arm.configuration)
        theirs_J = pinks.compute_jacobian(arm.configuration)
        order, their_order = np.argsort(h0), np.argsort(theirs_h)
        np.testing.assert_allclose(h0[order], theirs_h[their_order], atol=1e-12)
        if len(set(np.round(h0, 9))) == len(h0):  # no ties: the rows pair up one to one
            np.testing.assert_allclose(J[order], theirs_J[their_order], atol=1e-9)
        pairs = set(ours._closest_pairs(arm.configuration)[0])
        dq = rng.normal(size=arm.model.nv) * 1e-7
        arm.configuration.update(pin.integrate(arm.model, q, dq))
        if set(ours._closest_pairs(arm.configuration)[0]) != pairs or min(h0) < -ours.d_min:
            continue  # another pair became one of the closest, or a pair is in contact
        np.testing.assert_allclose(ours.compute_barrier(arm.configuration) - h0, J @ dq, atol=1e-8)
        checked += 1
    assert checked >= 20


def test_the_barriers_inequalities_are_their_rows_and_values():
    """Each barrier's QP rows are -J / dt and its bounds gain h (plus, for the walls, the rate
    of the motion the IK does not command, zero here), as Pink's inequalities are."""
    scene = load_scene(PUSH)
    arm = ArmController(scene, 0.02)
    arm.walls.set_motion(0.0, (0.0, 0.0, 0.0))
    q = arm.q.copy()
    q[3:] += np.random.default_rng(2).uniform(-0.5, 0.5, 6)
    arm.configuration.update(q)
    for barrier in (arm.self_collision, arm.walls):
        G, h = barrier.compute_qp_inequalities(arm.configuration, dt=0.04)
        np.testing.assert_allclose(G, -barrier.compute_jacobian(arm.configuration) / 0.04)
        np.testing.assert_allclose(h, barrier.gain * barrier.compute_barrier(arm.configuration))


# bench --simulate --seed 0 scene-0001 (a disc base with the UR10 pushing a 1.03 m door, its
# handle 7 cm from the free edge): the plan's base pose and door angle over the first 2 s of the
# push [s, m, m, rad, rad]
_CARRIED = np.array(
    [
        (7.5, -3.9894, -1.8121, 0.7748, 3.7154),
        (8.0, -3.9443, -1.7733, 0.6446, 3.5670),
        (8.5, -3.9104, -1.7515, 0.5003, 3.4186),
        (9.0, -3.8936, -1.7439, 0.3474, 3.2703),
        (9.5, -3.8980, -1.7451, 0.1924, 3.1221),
    ]
)


def _carried_lag(held_barrier_gain: float) -> float:
    """The IK's largest grip error [m] while a handle moving with the plan's door (0.3 rad/s)
    is held, its forearm and wrist 1 near the panel."""
    scene = generate_scenes(2, 0, FamilySettings(arm_reach=True))[1]
    world = World(scene)
    dt = 0.04  # [s] the simulator's control period
    arm = ArmController(
        scene, dt, ArmSettings(held_barrier_gain=held_barrier_gain), world.robot,
        wall_half_thickness=scene.wall_thickness / 2,
        panel_half_thickness=scene.door.thickness / 2,
    )  # fmt: skip

    def at(t: float):
        pose = np.array([np.interp(t, _CARRIED[:, 0], _CARRIED[:, k]) for k in (1, 2, 3)])
        door = float(np.interp(t, _CARRIED[:, 0], _CARRIED[:, 4]))
        grip = world.handle_pose(door, world.approach_angle(door, pose[:2], 1.0, 1), 1)
        return pose, door, grip

    pose, door, grip = at(_CARRIED[0, 0])
    arm.set_ee_target(*grip)
    for _ in range(100):  # onto the handle of the closed door
        assert arm.step(pose, door).ok
    assert np.linalg.norm(arm.grip_pose()[0] - grip[0]) < 2e-3
    worst = 0.0
    for t in np.arange(_CARRIED[0, 0], _CARRIED[-1, 0], dt):
        pose, door, grip = at(t)
        arm.set_ee_target(*grip)
        assert arm.step(pose, door, held=True).ok
        worst = max(worst, float(np.linalg.norm(arm.grip_pose()[0] - grip[0])))
    return worst


def test_a_held_handle_is_followed_near_the_panel():
    """While the hand holds the door, the door carries it: the IK must keep up with the handle.
    With the barriers' gain of a free arm (2/s) an arm point 5 cm off the panel could close on
    it at only 10 cm/s, the IK's arm fell 6.5 cm behind the handle here, and in MuJoCo the
    servos pulled the grasp with 424 N at p95 (a 60 N grasp slipped four times and the run
    failed). The held gain (10/s) keeps it within 1.5 cm."""
    assert _carried_lag(ArmSettings().held_barrier_gain) < 0.015
    assert _carried_lag(ArmSettings().barrier_gain) > 0.04  # the free arm's gain: the bug


def test_the_arm_only_qp_is_pinks_qp_with_the_base_held():
    """ArmController._solve drops the base's columns, the base task and the limits' rows for the
    base; with the base's velocity limited to 1e-9 (as the controller sets it) Pink's own
    nine-joint QP (solve_ik, a base task at the measured pose, ConfigurationLimit and
    VelocityLimit) is the same problem, so the arm's velocities agree, reaching or stowed, with
    the barriers near and far."""
    import pink
    from pink.limits import ConfigurationLimit, VelocityLimit
    from pink.tasks import FrameTask

    from doorway.manipulator import BASE_FRAME

    scene = load_scene(PUSH)
    world = World(scene)
    arm = ArmController(scene, 0.04)
    rng = np.random.default_rng(11)
    door0 = scene.door.closed_angle
    handle, _ = world.handle_pose(door0)
    base_task = FrameTask(BASE_FRAME, position_cost=50.0, orientation_cost=50.0)
    limits = [ConfigurationLimit(arm.model), VelocityLimit(arm.model)]
    compared = 0
    for k in range(40):
        door = door0 + rng.uniform(0.0, 0.6) * scene.door.swing
        if k % 4 == 3:
            arm.set_ee_target(None)
        else:
            arm.set_ee_target(*world.handle_pose(door))
        q = arm.q.copy()
        q[:3] = (handle[0] - rng.uniform(0.6, 1.0), handle[1] + rng.uniform(-0.3, 0.3), 0.0)
        q[3:] += rng.uniform(-0.4, 0.4, 6)
        q[3:] = np.clip(q[3:], arm.model.lowerPositionLimit[3:], arm.model.upperPositionLimit[3:])
        arm.configuration.update(q)
        arm.walls.set_door_angle(door)
        arm.walls.set_motion(0.0, (0.0, 0.0, 0.0))
        tasks = [arm.posture_task, arm.ee_task] if arm.reaching else [arm.posture_task]
        ours = arm._solve(tasks)
        base_task.set_target(arm.configuration.get_transform_frame_to_world(BASE_FRAME))
        try:
            theirs = pink.solve_ik(
                arm.configuration, [base_task, *tasks], arm.dt, solver="daqp",
                damping=arm.settings.damping, limits=limits, barriers=arm.barriers,
                safety_break=False,
            )  # fmt: skip
        except Exception:  # no solution to Pink's either: ours must say so too
            assert not np.all(np.isfinite(ours))
            continue
        assert np.all(np.abs(theirs[:3]) <= 1e-9 + 1e-12)
        np.testing.assert_allclose(ours, theirs[3:], rtol=0, atol=1e-6)  # [rad/s], up to 3.1
        compared += 1
    assert compared >= 30
