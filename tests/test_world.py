"""Every example scene compiles into a MuJoCo world that steps without a single warning."""

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from doorway.cli import example_scenes  # noqa: E402
from doorway.manipulator import READY  # noqa: E402
from doorway.scene import load_scene  # noqa: E402
from doorway.world import World, WorldSettings  # noqa: E402

HUSKY = sorted((example_scenes()[0].parent / "husky").glob("*.toml"))


@pytest.mark.parametrize("shape", ["husky", "disc"])
@pytest.mark.parametrize("path", example_scenes() + HUSKY, ids=lambda p: p.stem)
def test_example_world_steps_without_warnings(path, shape):
    scene = load_scene(path)
    world = World(scene, WorldSettings(closer_stiffness=5.0, base_shape=shape))
    world.set_base_pose(scene.start.x, scene.start.y, scene.start.heading)
    world.set_arm_q(np.array(READY))
    world.data.ctrl[world.drive_act] = (0.3, 0.0, 0.2)  # drive while stepping
    for _ in range(1000):
        mujoco.mj_step(world.model, world.data)
    counts = {mujoco.mjtWarning(i).name: int(w.number) for i, w in enumerate(world.data.warning)}
    assert not any(counts.values()), counts
    assert np.all(np.isfinite(world.data.qpos))
    # the base really drove: about 0.3 m/s for 2 s
    moved = np.hypot(world.base_pose()[0] - scene.start.x, world.base_pose()[1] - scene.start.y)
    assert 0.4 < moved < 0.8


def test_door_turns_on_its_hinge_only_under_a_torque():
    scene = load_scene(example_scenes()[0])
    world = World(scene)
    world.set_base_pose(scene.start.x - 1.0, scene.start.y, scene.start.heading)
    closed = world.door_angle()
    for _ in range(250):
        mujoco.mj_step(world.model, world.data)
    assert world.door_angle() == pytest.approx(closed, abs=1e-9)
    world.data.qfrc_applied[world.door_dof] = 20.0 * np.sign(scene.door.swing)
    for _ in range(250):
        mujoco.mj_step(world.model, world.data)
    assert (world.door_angle() - closed) * np.sign(scene.door.swing) > 0.05
    mujoco.mj_forward(world.model, world.data)
    for face in (1, -1):  # the IK's handle geometry is the simulator's, on both faces
        handle, R = world.handle_pose(world.door_angle(), 0.0, face)
        site = world.handle_sites[face]
        np.testing.assert_allclose(world.handle_position(face), handle, atol=1e-9)
        np.testing.assert_allclose(world.data.site_xmat[site].reshape(3, 3), R, atol=1e-9)
