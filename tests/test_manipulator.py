"""The one robot description gives the same robot to MuJoCo and to Pinocchio."""

import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
pin = pytest.importorskip("pinocchio")

from doorway.manipulator import (  # noqa: E402
    ARM_JOINTS,
    BASE_JOINTS,
    GRIP_FRAME,
    HUSKY_UR10,
    pinocchio_models,
    robot_urdf,
)
from doorway.world import World  # noqa: E402


def _mounted_scene():
    """A rectangle footprint with the UR10 off the base centre (forward and to the left)."""
    from doorway.scene import parse_scene

    return parse_scene(
        {
            "robot": {"drive": "unicycle", "footprint": [[0.45, 0.3], [-0.35, 0.3], [-0.35, -0.3],
                      [0.45, -0.3]], "arm_mount": [0.18, 0.07], "safety_margin": 0.04,
                      "reach": [0.4, 1.0], "max_speed": 0.6, "max_turn_rate": 1.0,
                      "max_door_rate": 0.6},
            "door": {"hinge": [0.0, -0.5], "closed_angle_deg": 90.0, "open_angle_deg": -90.0,
                     "width": 1.0, "handle_distance": 0.85},
            "start": {"pose": [-2.0, 0.0, 0.0]},
            "goal": {"pose": [2.0, 0.0, 0.0]},
        },
        source="test",
    )  # fmt: skip


@pytest.mark.parametrize("mounted", [False, True], ids=["centre", "mount-off-centre"])
def test_mujoco_and_pinocchio_forward_kinematics_agree(mounted):
    from doorway.scene import load_scene

    scene = _mounted_scene() if mounted else load_scene("examples/push-left.toml")
    world = World(scene)
    assert world.robot.mount_xy == tuple(scene.robot.arm_mount)
    model, _ = pinocchio_models(world.robot)
    data = model.createData()
    names = [model.names[i] for i in range(1, model.njoints)]
    assert names == [*BASE_JOINTS, *ARM_JOINTS]
    grip = model.getFrameId(GRIP_FRAME)
    rng = np.random.default_rng(4)
    for _ in range(50):
        q = np.concatenate([rng.uniform(-3, 3, 2), rng.uniform(-math.pi, math.pi, 7)])
        world.data.qpos[world.base_qpos] = q[:3]
        world.data.qpos[world.arm_qpos] = q[3:]
        mujoco.mj_kinematics(world.model, world.data)
        pin.framesForwardKinematics(model, data, q)
        T = data.oMf[grip]
        np.testing.assert_allclose(T.translation, world.grip_position(), atol=1e-6)
        R_mj = world.data.site_xmat[world.grip_site].reshape(3, 3)
        np.testing.assert_allclose(T.rotation, R_mj, atol=1e-6)


def test_dh_chain_reproduces_the_published_stretched_length():
    """At q = 0 the UR10 flange lies |a2| + |a3| out, d1 - d5 up... as the DH table says."""
    model, _ = pinocchio_models()
    data = model.createData()
    q = np.zeros(model.nq)
    pin.framesForwardKinematics(model, data, q)
    arm = HUSKY_UR10.arm
    flange = data.oMf[model.getFrameId("gripper")].translation
    # DH at q = 0: x = -(a2 + a3) forward after the mount's half turn, y = d4 + d6 sideways
    # (the mount yaw flips it), z = d1 - d5 above the mount
    assert flange[0] == pytest.approx(-(arm.a2 + arm.a3), abs=1e-9)
    assert abs(flange[1]) == pytest.approx(arm.d4 + arm.d6, abs=1e-9)
    assert flange[2] == pytest.approx(HUSKY_UR10.mount_height + arm.d1 - arm.d5, abs=1e-9)


def test_published_numbers_are_the_ones_used():
    arm = HUSKY_UR10.arm
    assert (arm.d1, arm.a2, arm.a3, arm.d4, arm.d5, arm.d6) == (
        0.1273,
        -0.612,
        -0.5723,
        0.163941,
        0.1157,
        0.0922,
    )
    assert arm.masses == (7.1, 12.7, 4.27, 2.0, 2.0, 0.365)
    base = HUSKY_UR10.base
    assert (base.length, base.width, base.mass) == (0.990, 0.670, 50.0)
    model, _ = pinocchio_models()
    arm_mass = sum(model.inertias[model.getJointId(j)].mass for j in ARM_JOINTS)
    assert arm_mass == pytest.approx(sum(arm.masses) + HUSKY_UR10.gripper.mass)


def test_urdf_is_well_formed_xml():
    import xml.etree.ElementTree as ET

    root = ET.fromstring(robot_urdf())
    joints = [j.get("name") for j in root.iter("joint") if j.get("type") != "fixed"]
    assert joints == [*BASE_JOINTS, *ARM_JOINTS]
