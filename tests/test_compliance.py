"""The held hand gives way to the hinge's reaction along the panel and the vertical
(doorway.compliance), and only there: the grasp's load falls, the door still opens as planned."""

import math

import numpy as np
import pytest

from doorway.compliance import ComplianceSettings, HoldCompliance

HINGE = np.array([1.0, -0.5])


def _settled(settings: ComplianceSettings, force, grip, periods: int = 400) -> np.ndarray:
    c = HoldCompliance(settings, dt=0.04)
    for _ in range(periods):
        offset = c.update(np.asarray(force, dtype=float), np.asarray(grip, dtype=float), HINGE)
    return offset


@pytest.mark.parametrize("angle", [0.0, 0.7, 2.0, -2.9])
def test_the_offset_follows_the_radial_and_vertical_force_only(angle):
    s = ComplianceSettings(compliance=5e-4, time_constant=0.4, max_offset=1.0)
    radial = np.array([math.cos(angle), math.sin(angle)])
    tangent = np.array([-radial[1], radial[0]])
    grip = np.array([*(HINGE + 0.8 * radial), 1.0])
    force = np.array([*(-30.0 * radial + 25.0 * tangent), 8.0])
    offset = _settled(s, force, grip)
    # along the panel: compliance x the radial force; along the door's motion: nothing
    assert offset[:2] @ radial == pytest.approx(5e-4 * -30.0, rel=1e-6)
    assert offset[:2] @ tangent == pytest.approx(0.0, abs=1e-12)
    assert offset[2] == pytest.approx(5e-4 * 8.0, rel=1e-6)


def test_the_offset_is_filtered_and_bounded():
    s = ComplianceSettings(compliance=5e-4, time_constant=0.4, max_offset=0.03)
    c = HoldCompliance(s, dt=0.04)
    grip, force = np.array([1.8, -0.5, 1.0]), np.array([-40.0, 0.0, 0.0])
    first = c.update(force, grip, HINGE)
    assert first[0] == pytest.approx(0.1 * 5e-4 * -40.0)  # dt / time_constant of the way
    big = _settled(s, np.array([-1000.0, 0.0, 0.0]), grip)
    assert np.linalg.norm(big) == pytest.approx(0.03)
    c.reset()
    assert not c.offset.any()


def test_no_compliance_is_a_stiff_hold():
    s = ComplianceSettings(compliance=0.0)
    assert not _settled(s, [50.0, 20.0, 10.0], [1.8, -0.5, 1.0]).any()


def test_the_grasp_wrench_is_the_pull_on_the_hand_towards_the_bar():
    """The equality's three rows are the world-frame force on the grip point: closed with the
    hand off the bar, it pulls the hand towards the bar."""
    mujoco = pytest.importorskip("mujoco")
    from doorway.cli import example_scenes
    from doorway.manipulator import READY
    from doorway.scene import load_scene
    from doorway.world import World

    scene = load_scene(example_scenes()[0].parent / "husky" / "husky-push.toml")
    world = World(scene)
    world.set_base_pose(scene.start.x, scene.start.y, scene.start.heading)
    world.set_arm_q(np.array(READY))
    mujoco.mj_forward(world.model, world.data)
    assert not world.grasp_wrench().any()  # nothing held
    world.set_grasp(True, 1)
    mujoco.mj_step(world.model, world.data)
    gap = world.handle_position(1) - world.grip_position()
    f = world.grasp_wrench()
    assert float(f @ gap) > 0.9 * np.linalg.norm(f) * np.linalg.norm(gap)
    assert world.grasp_force() == pytest.approx(np.linalg.norm(f))


@pytest.mark.slow
def test_a_compliant_hold_carries_less_and_still_opens_the_door():
    """husky-push: the stiff hold's grasp carried 63 N at p95 (64 N of it along the panel); the
    compliant one less than two thirds of that, and the run still succeeds with the door open."""
    from doorway.cli import example_scenes
    from doorway.planning.planner import plan
    from doorway.scene import load_scene
    from doorway.simulation import SimSettings, simulate

    scene = load_scene(example_scenes()[0].parent / "husky" / "husky-push.toml")
    p = plan(scene)
    stiff = simulate(scene, p, SimSettings(hold=ComplianceSettings(compliance=0.0))).metrics
    compliant = simulate(scene, p, SimSettings()).metrics
    assert compliant["success"] is True, compliant
    assert compliant["collisions"] == 0
    assert compliant["grasp_force_n_p95"] < 0.67 * stiff["grasp_force_n_p95"]
    assert compliant["final_door_angle_deg"] >= 0.9 * stiff["final_door_angle_deg"]
