"""Pink IK of the Husky + UR10: the wall barrier's Jacobian, and reaching a handle."""

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
pytest.importorskip("pink")

from doorway.arm_controller import ArmController  # noqa: E402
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
