"""Robot presets: the husky-ur10 reach band, checked against an IK of our own on Pinocchio's
model of the same robot, and the preset's keys as a scene."""

from __future__ import annotations

import math

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from doorway.manipulator import GRIP_FRAME, READY, pinocchio_models  # noqa: E402
from doorway.robots import ELBOW_MARGIN, PRESETS, WRIST_CLEARANCE, arm_reach  # noqa: E402
from doorway.scene import HANDLE_HEIGHT_RANGE, parse_scene  # noqa: E402

PRESET = PRESETS["husky-ur10"]
ARM = PRESET.manipulator
HEIGHTS = (0.865, 0.95, 1.22)  # [m] ADA lowest, the default, ADA highest
POSITION_TOL = 1e-4  # [m] the IK has converged
ANGLE_TOL = 1e-3  # [rad]


@pytest.fixture(scope="module")
def model():
    m, _ = pinocchio_models(ARM)
    return m


def level_grasp(psi: float) -> np.ndarray:
    """Grip frame of a level grasp looking along heading ``psi``: z (approach) horizontal along
    the line of sight, x (fingers) down."""
    z = np.array([math.cos(psi), math.sin(psi), 0.0])
    x = np.array([0.0, 0.0, -1.0])
    return np.column_stack([x, np.cross(z, x), z])


def arm_axis(base) -> np.ndarray:
    """The arm's base axis in the world at base pose (x, y, heading) [m]."""
    c, s = math.cos(base[2]), math.sin(base[2])
    mx, my = ARM.mount_xy
    return np.array([base[0] + c * mx - s * my, base[1] + s * mx + c * my])


class GripIK:
    """Damped least squares on the six arm joints, the base fixed, Pinocchio's frame Jacobian."""

    def __init__(self, model) -> None:
        self.model = model
        self.data = model.createData()
        self.grip = model.getFrameId(GRIP_FRAME)
        self.wrist = model.getFrameId("wrist_1_link")

    def error(self, q: np.ndarray, p_t: np.ndarray, R_t: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(self.model, self.data, q)
        T = self.data.oMf[self.grip]
        return np.concatenate([p_t - T.translation, pin.log3(R_t @ T.rotation.T)])

    def solve(self, q, p_t, R_t, iterations: int = 100, damping: float = 1e-6) -> np.ndarray:
        q = q.copy()
        for _ in range(iterations):
            err = self.error(q, p_t, R_t)
            if np.linalg.norm(err) < 1e-10:
                break
            J = pin.computeFrameJacobian(
                self.model, self.data, q, self.grip, pin.LOCAL_WORLD_ALIGNED
            )[:, 3:]
            q[3:] += J.T @ np.linalg.solve(J @ J.T + damping * np.eye(6), err)
        return q

    def reach_out(self, base, psi: float, height: float, r: float):
        """Grip point at horizontal distance r [m] from the arm's base axis along ``psi``, at
        ``height`` [m]: continuation from 0.8 m in 1 cm steps from the ready posture.

        Returns (q, position error [m], angle error [rad], elbow [rad], wrist_1 distance from the
        arm's base axis [m])."""
        mount = arm_axis(base)
        q = np.concatenate([base, READY])
        q[3] = psi - base[2]  # shoulder_pan = 0 reaches along the base's x
        R_t = level_grasp(psi)
        start = 0.8  # [m]
        n = max(1, math.ceil(abs(r - start) / 0.01))
        for rk in np.linspace(start, r, n + 1):
            p_t = np.array([*(mount + rk * np.array([math.cos(psi), math.sin(psi)])), height])
            q = self.solve(q, p_t, R_t)
        q = self.solve(q, p_t, R_t, iterations=300)
        err = self.error(q, p_t, R_t)
        wrist = self.data.oMf[self.wrist].translation[:2]
        return (
            q,
            float(np.linalg.norm(err[:3])),
            float(np.linalg.norm(err[3:])),
            float(q[5]),
            float(np.linalg.norm(wrist - mount)),
        )


@pytest.mark.parametrize("height", HEIGHTS)
def test_reach_band_is_non_empty_and_the_preset_lies_inside(height):
    lo, hi = arm_reach(ARM, height)
    assert 0.0 < lo < hi
    r_min, r_max = PRESET.reach(height)
    assert lo < r_min < r_max < hi


def test_reach_band_shrinks_at_the_ada_upper_height():
    lo_d, hi_d = arm_reach(ARM, 0.95)
    lo_u, hi_u = arm_reach(ARM, HANDLE_HEIGHT_RANGE[1])
    assert hi_u - lo_u < hi_d - lo_d
    assert hi_u < hi_d  # a higher handle is reached less far out


@pytest.mark.parametrize("height", HEIGHTS)
def test_pinocchio_ik_holds_a_level_grasp_everywhere_in_the_preset_reach(model, height):
    """Distances inside Preset.reach(h), random base poses and lines of sight: our IK on
    Pinocchio's model puts the grip point on the handle with the gripper level, looking along
    the line of sight, with the elbow and wrist where the preset's criteria want them."""
    ik = GripIK(model)
    r_min, r_max = PRESET.reach(height)
    rng = np.random.default_rng(round(1000 * height))
    for r in (r_min, r_max, *rng.uniform(r_min, r_max, 2)):
        base = np.array([*rng.uniform(-3.0, 3.0, 2), rng.uniform(-math.pi, math.pi)])
        psi = float(rng.uniform(-math.pi, math.pi))
        _, pos, ang, elbow, wrist = ik.reach_out(base, psi, height, float(r))
        where = f"h = {height} m, r = {r:.3f} m"
        assert pos < POSITION_TOL and ang < ANGLE_TOL, f"{where}: not reached ({pos:.3g} m)"
        assert abs(math.sin(elbow)) >= math.sin(ELBOW_MARGIN), f"{where}: elbow {elbow:.3f}"
        assert wrist >= WRIST_CLEARANCE, f"{where}: wrist {wrist:.3f} m from the base axis"


@pytest.mark.parametrize("height", HEIGHTS)
def test_beyond_the_raw_reach_band_the_arm_does_not_hold_the_grasp(model, height):
    """Walking the grip point outward along the ready posture's branch (1 cm steps, as
    arm_reach does): past arm_reach's upper bound the grasp holds only with the elbow within
    ELBOW_MARGIN of straight, and it is lost within 8 cm of the bound.

    (The bound is the elbow margin, not the stretched arm: the stretched arm holds the level
    grasp about 5 cm further out. Other IK branches, e.g. the wrist below the grip point, reach
    further still; arm_reach follows the branch the simulator's arm starts on.)"""
    ik = GripIK(model)
    _, hi = arm_reach(ARM, height)
    rng = np.random.default_rng(round(1000 * height))
    base = np.array([*rng.uniform(-3.0, 3.0, 2), rng.uniform(-math.pi, math.pi)])
    psi = float(rng.uniform(-math.pi, math.pi))
    q, pos, ang, _, _ = ik.reach_out(base, psi, height, hi)
    assert pos < POSITION_TOL and ang < ANGLE_TOL
    direction = np.array([math.cos(psi), math.sin(psi)])
    lost_at = None
    for r in np.arange(hi + 0.01, hi + 0.085, 0.01):
        p_t = np.array([*(arm_axis(base) + r * direction), height])
        q = ik.solve(q, p_t, level_grasp(psi))
        err = ik.error(q, p_t, level_grasp(psi))
        if np.linalg.norm(err[:3]) > 1e-3 or np.linalg.norm(err[3:]) > 1e-2:
            lost_at = r
            break
        assert abs(math.sin(q[5])) < math.sin(ELBOW_MARGIN), f"r = {r:.2f} m is in the band"
    assert lost_at is not None, "the arm still holds the grasp 8 cm beyond the band"


def test_preset_robot_keys_give_a_scene_that_loads():
    height = 1.05  # [m]
    door = {
        "hinge": [0.0, -0.7],
        "closed_angle_deg": 90.0,
        "open_angle_deg": -90.0,
        "width": 1.4,
        "handle_distance": 1.25,
        "handle_height": height,
    }
    rest = {
        "door": door,
        "start": {"pose": [-2.6, 0.0, 0.0]},
        "goal": {"pose": [2.6, 0.0, 0.0]},
    }
    explicit = parse_scene({"robot": PRESET.robot_keys(height), **rest})
    by_name = parse_scene({"robot": {"preset": PRESET.name}, **rest})
    assert by_name.robot.preset == PRESET.name and explicit.robot.preset is None
    assert explicit.robot.to_dict() == by_name.robot.to_dict()
    assert explicit.robot.reach == PRESET.reach(height)
    assert explicit.robot.shape.width == pytest.approx(ARM.base.width)


def test_the_preset_reach_accounts_for_the_handle_standing_off_the_panel():
    # the arm's band is to the grip point; the planner measures to the handle on the panel,
    # up to handle_offset farther: the preset's r_min is raised by it
    lo0, hi0 = PRESET.reach(0.95, 0.0)
    lo, hi = PRESET.reach(0.95, 0.09)
    assert lo == pytest.approx(lo0 + 0.09) and hi == hi0


def test_a_preset_scene_round_trips_with_its_preset_name():
    from doorway.scene import parse_scene

    rest = {
        "door": {
            "hinge": [0.0, -0.4575],
            "closed_angle_deg": 90.0,
            "open_angle_deg": -90.0,
            "width": 0.915,
            "handle_distance": 0.845,
        },
        "start": {"pose": [-2.4, 0.0, 0.0]},
        "goal": {"pose": [2.4, 0.0, 0.0]},
    }
    scene = parse_scene({"robot": {"preset": "husky-ur10"}, **rest})
    assert parse_scene(scene.to_toml_dict()) == scene


def _pinocchio_overhang(m, q: np.ndarray) -> float:
    """How far the arm's wall-barrier points (doorway.arm_controller.wall_points, Pinocchio's
    kinematics) stand out of the base's outline: the same quantity as robots.arm_overhang by
    another model of the arm, gripper points aside."""
    from doorway.arm_controller import wall_points

    model, _ = pinocchio_models(m)
    data = model.createData()
    full = np.zeros(model.nq)
    full[3:] = q
    pin.framesForwardKinematics(model, data, full)
    fp = m.footprint
    hx, hy = m.base.length / 2, m.base.width / 2
    v = fp.array if fp is not None else np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    worst = -math.inf
    for name, off, radius, *_ in wall_points(m):
        if name in ("gripper", GRIP_FRAME):
            continue
        frame = data.oMf[model.getFrameId(name)]
        p = (frame.translation + frame.rotation @ np.asarray(off))[:2]
        edges = [(v[i], v[(i + 1) % len(v)]) for i in range(len(v))]
        out = max(((b - a)[1] * (p - a)[0] - (b - a)[0] * (p - a)[1]) / np.linalg.norm(b - a)
                  for a, b in edges)  # fmt: skip
        worst = max(worst, out + radius)
    return worst


def test_stowed_arm_is_turned_over_a_base_it_stands_out_of():
    """The stowed arm of the Husky preset lies over its base; an arm mounted 0.14 m from the
    side of a 0.84 x 0.68 m base (seed 2 scene-0077 of bench --simulate) stood 0.1 m out of it
    in ``STOWED`` and touched the wall as the base drove on: its stow is turned over the base.
    The overhang is checked against Pinocchio's kinematics of the same arm."""
    from dataclasses import replace

    from doorway.footprint import Footprint
    from doorway.manipulator import STOWED
    from doorway.robots import STOW_PANS, arm_overhang, link_frames, stowed_posture

    husky = ARM
    box = Footprint.polygon([[0.42, 0.34], [-0.42, 0.34], [-0.42, -0.34], [0.42, -0.34]])
    edge = replace(ARM, footprint=box, mount_xy=(-0.18, 0.20))
    rng = np.random.default_rng(5)
    for m in (husky, edge):
        model, _ = pinocchio_models(m)
        data = model.createData()
        for _ in range(5):
            q = np.array(STOWED) + rng.uniform(-1.0, 1.0, 6)
            # the gripper's points are extra in arm_overhang: it is at least the capsules'
            assert arm_overhang(m, q) >= _pinocchio_overhang(m, q) - 1e-9
            full = np.zeros(model.nq)
            full[3:] = q
            pin.framesForwardKinematics(model, data, full)
            for (origin, rotation), link in zip(link_frames(m, q), m.links(), strict=True):
                frame = data.oMf[model.getFrameId(link.name)]
                np.testing.assert_allclose(origin, frame.translation, atol=1e-9)
                np.testing.assert_allclose(rotation, frame.rotation, atol=1e-9)
    np.testing.assert_array_equal(stowed_posture(husky), STOWED)
    assert arm_overhang(husky, np.array(STOWED)) < 0.0
    assert arm_overhang(edge, np.array(STOWED)) > 0.05
    turned = stowed_posture(edge)
    assert not turned.flags.writeable  # cached: shared by every run
    np.testing.assert_array_equal(turned[1:], STOWED[1:])
    assert arm_overhang(edge, turned) <= 0.0
    assert _pinocchio_overhang(edge, turned) <= 0.0
    # the least turn that does it: no pan nearer STOWED's keeps the arm over the base
    for pan in STOW_PANS[np.abs(STOW_PANS) < abs(turned[0]) - 1e-9]:
        q = np.array(STOWED)
        q[0] = pan
        assert arm_overhang(edge, q) > 0.0


def test_robots_json_carries_every_number_a_scene_gets_from_the_preset(capsys):
    import json

    from doorway.cli import main

    assert main(["robots", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    entry = data["presets"][PRESET.name]
    assert data["robots"] == list(PRESETS) and entry["sources"]
    for height in ("0.865", "0.95", "1.22"):
        keys = entry["robot_keys_by_handle_height"][height]
        rest = {
            "door": {"hinge": [0.0, -0.4575], "closed_angle_deg": 90.0, "open_angle_deg": -90.0,
                     "width": 0.915, "handle_distance": 0.8, "handle_height": float(height)},
            "start": {"pose": [-2.6, 0.0, 0.0]},
            "goal": {"pose": [2.6, 0.0, 0.0]},
        }  # fmt: skip
        by_name = parse_scene({"robot": {"preset": PRESET.name}, **rest})
        assert parse_scene({"robot": keys, **rest}).robot.to_dict() == by_name.robot.to_dict()
