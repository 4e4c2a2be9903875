"""Every example scene compiles into a MuJoCo world that steps without a single warning, with the
scene's robot (its [robot] outline and arm mount) and door (any width, its handle's height)."""

import math
from dataclasses import replace

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from doorway.cli import example_scenes  # noqa: E402
from doorway.manipulator import READY  # noqa: E402
from doorway.scene import load_scene, parse_scene  # noqa: E402
from doorway.world import World, door_inertia  # noqa: E402

HUSKY = sorted((example_scenes()[0].parent / "husky").glob("*.toml"))


def _drive_and_check(world, scene, steps: int = 1000) -> None:
    """Drive at 0.3 m/s while turning for ``steps`` physics steps; fail on any MuJoCo warning."""
    world.set_base_pose(scene.start.x, scene.start.y, scene.start.heading)
    world.set_arm_q(np.array(READY))
    world.data.ctrl[world.drive_act] = (0.3, 0.0, 0.2)
    for _ in range(steps):
        mujoco.mj_step(world.model, world.data)
    counts = {mujoco.mjtWarning(i).name: int(w.number) for i, w in enumerate(world.data.warning)}
    assert not any(counts.values()), counts
    assert np.all(np.isfinite(world.data.qpos))
    # the base really drove: about 0.3 m/s
    moved = np.hypot(world.base_pose()[0] - scene.start.x, world.base_pose()[1] - scene.start.y)
    t = steps * world.model.opt.timestep
    assert 0.2 * t < moved < 0.4 * t


@pytest.mark.parametrize("path", example_scenes() + HUSKY, ids=lambda p: p.stem)
def test_example_world_steps_without_warnings(path):
    scene = load_scene(path)
    scene = replace(scene, door=replace(scene.door, closer_stiffness=5.0))
    _drive_and_check(World(scene), scene)


def _scene(robot: dict, width: float = 1.0, **door) -> object:
    half = width / 2
    return parse_scene(
        {
            "name": "t",
            "robot": robot,
            "door": {"hinge": [0.0, -half], "closed_angle_deg": 90.0, "open_angle_deg": -90.0,
                     "width": width, "handle_distance": 0.85 * width, **door},
            "start": {"pose": [-2.0, 0.0, 0.0]},
            "goal": {"pose": [2.0, 0.0, 0.0]},
        },
        source="test",
    )  # fmt: skip


DISC = {"drive": "unicycle", "radius": 0.25, "safety_margin": 0.03, "reach": [0.35, 0.9],
        "max_speed": 0.6, "max_turn_rate": 1.0, "max_door_rate": 0.6}  # fmt: skip


@pytest.mark.parametrize("width", [0.6, 0.7, 0.815, 0.915, 1.0, 1.2, 1.5])
def test_doors_of_every_standard_width_load_and_step_without_warnings(width):
    """Regression: a 0.815 m door did not compile ("inertia must satisfy A + B >= C")."""
    scene = _scene(DISC, width)
    world = World(scene)
    _drive_and_check(world, scene, steps=500)
    world.data.qfrc_applied[world.door_dof] = 15.0 * np.sign(scene.door.swing)
    for _ in range(500):  # the door swings freely too
        mujoco.mj_step(world.model, world.data)
    counts = [int(w.number) for w in world.data.warning]
    assert not any(counts)
    assert abs(world.door_angle() - scene.door.closed_angle) > 0.05


def test_door_inertia_is_a_solid_slab():
    a, b, c = door_inertia(20.0, 0.815, 2.0, 0.04)
    assert a == pytest.approx(20.0 * (0.04**2 + 2.0**2) / 12)
    assert b == pytest.approx(20.0 * (0.815**2 + 2.0**2) / 12)
    assert c == pytest.approx(20.0 * (0.815**2 + 0.04**2) / 12)
    assert a + b > c and b + c > a and a + c > b  # strictly: no rounding can break it


def _base_geoms(world):
    m = world.model
    body = m.body("base_link").id
    return [i for i in range(m.ngeom) if m.geom_bodyid[i] == body]


def _planar_outline(world, geom) -> np.ndarray:
    """World (x, y) outline of a base collision geom, by its type [m]."""
    m, d = world.model, world.data
    mujoco.mj_forward(m, d)
    c, R, size = d.geom_xpos[geom], d.geom_xmat[geom].reshape(3, 3), m.geom_size[geom]
    if m.geom_type[geom] == mujoco.mjtGeom.mjGEOM_BOX:
        sx, sy = size[0], size[1]
        local = np.array([[sx, sy, 0], [-sx, sy, 0], [-sx, -sy, 0], [sx, -sy, 0]])
        return (c + local @ R.T)[:, :2]
    assert m.geom_type[geom] == mujoco.mjtGeom.mjGEOM_MESH
    mesh = m.geom_dataid[geom]
    a, n = m.mesh_vertadr[mesh], m.mesh_vertnum[mesh]
    return (c + m.mesh_vert[a : a + n] @ R.T)[:, :2]


@pytest.mark.parametrize(
    "robot",
    [
        {"footprint": [[0.4, 0.3], [-0.3, 0.3], [-0.3, -0.3], [0.4, -0.3]], "arm_mount": [0.1, 0]},
        {"footprint": [[0.45, 0.0], [0.1, 0.3], [-0.35, 0.25], [-0.35, -0.25], [0.1, -0.3]],
         "arm_mount": [0.0, 0.05]},
        {"preset": "husky-ur10"},
    ],
    ids=["rectangle", "pentagon", "husky-ur10"],
)  # fmt: skip
def test_the_simulated_base_is_the_scenes_footprint(robot):
    if "preset" not in robot:
        robot = {**DISC, **robot}
        robot.pop("radius")
    scene = _scene(robot, 1.0 if "preset" not in robot else 0.9)
    world = World(scene)
    pose = (0.7, -1.2, 0.6)
    world.set_base_pose(*pose)
    colliding = [g for g in _base_geoms(world) if world.model.geom_contype[g]]
    assert len(colliding) == 1
    got = _planar_outline(world, colliding[0])
    want = scene.robot.shape.world_vertices(*pose)
    # the same points (mesh vertices come twice, bottom and top of the prism)
    for p in want:
        assert np.min(np.linalg.norm(got - p, axis=1)) < 1e-6
    for p in got:
        assert np.min(np.linalg.norm(want - p, axis=1)) < 1e-6
    # the arm stands on its mount: the shoulder's axis is at arm_mount in the base frame
    m, d = world.model, world.data
    shoulder = d.xpos[m.body("shoulder_link").id][:2]
    mx, my = scene.robot.arm_mount
    c, s = math.cos(pose[2]), math.sin(pose[2])
    np.testing.assert_allclose(shoulder, (pose[0] + c * mx - s * my, pose[1] + s * mx + c * my),
                               atol=1e-9)  # fmt: skip
    drawn = [g for g in _base_geoms(world) if not world.model.geom_contype[g]]
    assert bool(drawn) == ("preset" in robot)  # wheels only where they lie inside the outline


def test_a_disc_base_is_a_cylinder_and_nothing_else_is_drawn():
    scene = _scene(DISC)
    world = World(scene)
    (geom,) = _base_geoms(world)
    assert world.model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_CYLINDER
    assert world.model.geom_size[geom][0] == pytest.approx(0.25)


def test_the_handle_is_at_the_scenes_height_and_offset():
    scene = _scene(DISC, 1.0, handle_height=1.05, handle_offset=0.07)
    world = World(scene)
    mujoco.mj_forward(world.model, world.data)
    for face in (1, -1):
        p = world.handle_position(face)
        assert p[2] == pytest.approx(1.05)
        assert abs(p[0]) == pytest.approx(0.07)  # the wall is the y axis: x is off the panel
        np.testing.assert_allclose(world.handle_pose(scene.door.closed_angle, 0.0, face)[0], p,
                                   atol=1e-9)  # fmt: skip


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


def test_a_one_handle_door_has_its_bar_on_the_start_side_only():
    both, one = _scene(DISC, 1.0), _scene(DISC, 1.0, handles="start_side")
    bars = {}
    for name, scene in (("both", both), ("one", one)):
        world = World(scene)
        mujoco.mj_forward(world.model, world.data)
        ids = [
            i for i in range(world.model.ngeom) if world.model.geom(i).name.startswith("handle_bar")
        ]
        bars[name] = {world.model.geom(i).name: world.data.geom_xpos[i].copy() for i in ids}
        _drive_and_check(world, scene)  # loads and steps without a MuJoCo warning
    assert set(bars["both"]) == {"handle_bar_start_side", "handle_bar_goal_side"}
    assert set(bars["one"]) == {"handle_bar_start_side"}
    # the start is at x < 0 of the wall on the y axis: the start-side bar stands at x < 0
    assert bars["one"]["handle_bar_start_side"][0] < 0.0
    np.testing.assert_allclose(bars["one"]["handle_bar_start_side"],
                               bars["both"]["handle_bar_start_side"])  # fmt: skip
