"""Robot presets: real mobile manipulators as ``[robot] preset = "NAME"``.

A preset fills every ``[robot]`` key (footprint, arm mount, limits) from the robot description
that ``doorway simulate`` builds (:mod:`doorway.manipulator`), and its ``reach`` is computed from
the arm's kinematics at the door's ``handle_height`` (:func:`arm_reach`), not typed in. Any key
the scene gives explicitly overrides the preset's value.

Sources of the numbers are listed with each preset (``doorway robots`` prints them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from .manipulator import HUSKY_UR10, READY, STOWED, Manipulator

DEFAULT_HANDLE_OFFSET = 0.09  # [m] as scene.DEFAULT_HANDLE_OFFSET (scene imports this module)

REACH_INSET = 0.05  # [m] the preset's reach is this much inside what the arm reaches
ELBOW_MARGIN = 0.6  # [rad] a grasp must keep the elbow this far from straight (singular)
WRIST_CLEARANCE = 0.25  # [m] least horizontal distance of the wrist from the arm's base axis


@dataclass(frozen=True)
class Preset:
    """A robot as ``[robot]`` keys, with the model the simulator builds and the sources."""

    name: str
    summary: str
    manipulator: Manipulator
    drive: str
    max_speed: float  # [m/s]
    max_turn_rate: float  # [rad/s]
    max_door_rate: float  # [rad/s]
    safety_margin: float  # [m]
    arm_radius: float  # [m] link radius of the planar arm model
    sources: dict[str, str] = field(default_factory=dict)

    @property
    def footprint(self) -> list[list[float]]:
        """The base's outline, base frame, counter-clockwise [m]."""
        return [list(v) for v in self.manipulator.box_outline.vertices]

    @property
    def arm_mount(self) -> list[float]:
        return list(self.manipulator.mount_xy)

    def reach(
        self, handle_height: float, handle_offset: float = DEFAULT_HANDLE_OFFSET
    ) -> tuple[float, float]:
        """(r_min, r_max) arm-mount-to-handle distances for a grasp at this height [m].

        :func:`arm_reach` is the arm's band to the grip point, which stands ``handle_offset``
        [m] off the panel on the robot's side; the planner measures to the handle on the panel,
        up to that much farther: r_min is raised by it (r_max is then conservative).
        """
        lo, hi = arm_reach(self.manipulator, round(float(handle_height), 4))
        return (round(lo + REACH_INSET + handle_offset, 3), round(hi - REACH_INSET, 3))

    def robot_keys(
        self, handle_height: float, handle_offset: float = DEFAULT_HANDLE_OFFSET
    ) -> dict[str, Any]:
        """Every ``[robot]`` key of this preset for a handle at ``handle_height`` [m] standing
        ``handle_offset`` [m] off the panel."""
        return {
            "drive": self.drive,
            "footprint": self.footprint,
            "arm_mount": self.arm_mount,
            "arm_radius": self.arm_radius,
            "reach": list(self.reach(handle_height, handle_offset)),
            "safety_margin": self.safety_margin,
            "max_speed": self.max_speed,
            "max_turn_rate": self.max_turn_rate,
            "max_door_rate": self.max_door_rate,
        }


HUSKY = (
    "Clearpath Robotics, Husky A200 spec sheet: 990 x 670 x 390 mm, 50 kg, max speed 1.0 m/s "
    "(planned at 0.6 m/s, headroom for the tracker)"
)
UR10_DH = (
    "Universal Robots, UR10 (CB3) DH parameters: d1 0.1273, a2 -0.612, a3 -0.5723, d4 0.163941, "
    "d5 0.1157, d6 0.0922 m"
)

PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset(
            name="husky-ur10",
            summary="Clearpath Husky A200 with a UR10 on its top plate, centre axis",
            manipulator=HUSKY_UR10,
            drive="unicycle",
            max_speed=0.6,
            max_turn_rate=1.0,
            max_door_rate=0.6,
            safety_margin=0.04,
            arm_radius=0.06,
            sources={
                "footprint": HUSKY,
                "arm": UR10_DH,
                "arm_radius": "forearm capsule 0.055 m of the simulator's UR10 model, rounded up",
                "reach": f"UR10 kinematics at the handle height, {REACH_INSET} m inside, "
                f"elbow at least {ELBOW_MARGIN} rad from straight",
                "mount": "UR10 flange on the top plate, 0.39 m above the floor, base centre",
            },
        ),
    )
}


# ---- the arm's reach at a handle height -------------------------------------------------------


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def grip_pose(m: Manipulator, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(grip point, grip rotation, wrist_1 origin) in the base frame for arm joints ``q``."""
    frames = link_frames(m, q)
    wrist = next((f[0] for f, link in zip(frames, _chain(m), strict=True) if link[3]), np.zeros(3))
    p, R = frames[-1]
    return p + R @ np.asarray(m.grip_offset), R, wrist


def link_frames(m: Manipulator, q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """(origin, rotation) of each link of ``m.links()`` in the base frame for arm joints ``q``."""
    R, p = np.eye(3), np.zeros(3)
    out = []
    for i, (origin, fixed, revolute, _) in enumerate(_chain(m)):
        p = p + R @ origin
        R = R @ fixed
        if revolute:
            R = R @ _rz(float(q[i]))
        out.append((p, R))
    return out


STOW_PANS = np.radians(np.arange(-180.0, 180.0, 5.0))  # [rad] shoulder pans tried for the stow


def arm_overhang(m: Manipulator, q: np.ndarray) -> float:
    """How far [m] the arm at joints ``q`` stands out of the base's outline seen from above
    (negative: inside by that much). The points are those of the arm's capsules (ends and
    middle) and the gripper's boxes (centres) with their radii; the outline is ``m.footprint``,
    or the Husky's box without one. Walls are full height, so an arm above the base still hits
    them where it stands out."""
    points = []
    for (p, R), link in zip(link_frames(m, q), m.links(), strict=True):
        for c in link.capsules:
            a, b = np.asarray(c.start), np.asarray(c.end)
            points += [(p + R @ e, c.radius) for e in (a, 0.5 * (a + b), b)]
        for box in link.boxes:
            points.append((p + R @ np.asarray(box.center), float(np.linalg.norm(box.half_size))))
    xy = np.array([pt[0][:2] for pt in points])
    r = np.array([pt[1] for pt in points])
    return float(np.max(m.outline.outside(xy) + r))


@lru_cache(maxsize=32)
def stowed_posture(m: Manipulator) -> np.ndarray:
    """The posture the arm is stowed in (joints (6,) [rad], read-only): ``STOWED`` where it lies
    over the base's outline, else ``STOWED`` with the least turn of the shoulder pan (5 degree
    steps) that brings it over the base, or failing that the least turn that leaves it standing
    out least (to 1 mm). The planner keeps the footprint off walls, not an arm beside it: an arm
    mounted 0.14 m from the side of its base stood 0.1 m out in ``STOWED`` and touched the wall
    as the base drove on. The Husky preset's UR10, on the base's centre, keeps ``STOWED``."""
    q = np.array(STOWED, dtype=float)
    if arm_overhang(m, q) > 0.0:
        trials = []
        for pan in sorted(STOW_PANS, key=abs):  # the least turn first
            trial = q.copy()
            trial[0] = pan
            trials.append((arm_overhang(m, trial), trial))
        # the least turn that is inside, or within 1 mm of the least overhang (a disc base with
        # its arm on the centre stands out as far at every pan: no turn is worth making)
        least = min(over for over, _ in trials)
        limit = 0.0 if least <= 0.0 else least + 1e-3
        q = next(t for over, t in trials if over <= limit)
    q.setflags(write=False)
    return q


@lru_cache(maxsize=8)
def _chain(m: Manipulator) -> tuple[tuple[np.ndarray, np.ndarray, bool, bool], ...]:
    """(origin, fixed rotation, revolute?, is wrist_1?) of each link below the base."""
    return tuple(
        (
            np.asarray(link.origin, dtype=float),
            _rz(m.mount_yaw) if i == 0 else _rx(link.rotation_x),
            link.joint is not None,
            link.name == "wrist_1_link",
        )
        for i, link in enumerate(m.links())
    )


def _target_rotation() -> np.ndarray:
    """Grip frame of a horizontal grasp looking along +x: z (approach) +x, x (fingers) down."""
    z, x = np.array([1.0, 0, 0]), np.array([0, 0, -1.0])
    return np.column_stack([x, np.cross(z, x), z])


def _solve(m: Manipulator, q: np.ndarray, target: np.ndarray, R_t: np.ndarray) -> np.ndarray:
    """Damped least-squares IK (numerical Jacobian) on position and orientation from ``q``."""
    for _ in range(60):
        p, R, _ = grip_pose(m, q)
        err = np.concatenate([target - p, _rotation_error(R_t, R)])
        if np.linalg.norm(err) < 1e-7:
            break
        J = np.zeros((6, 6))
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = 1e-6
            p2, R2, _ = grip_pose(m, q + dq)
            e2 = np.concatenate([target - p2, _rotation_error(R_t, R2)])
            J[:, j] = (err - e2) / 1e-6
        q = q + J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(6), err)
    return q


def _vee(S: np.ndarray) -> np.ndarray:
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def _rotation_error(R_t: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Rotation vector [rad] (axis times angle) that turns ``R`` into ``R_t``: log of R_t R^T.

    (Not the skew part vee(R_t R^T - R R_t^T) / 2 = sin(angle) axis, which is zero again at
    180 degrees: an IK driven by it settles with the gripper turned half a turn.)
    """
    E = R_t @ R.T
    cos = float(np.clip((np.trace(E) - 1.0) / 2.0, -1.0, 1.0))
    angle = math.acos(cos)
    skew = 0.5 * _vee(E - E.T)  # sin(angle) * axis
    if angle < 1e-6:
        return skew
    if math.pi - angle < 1e-6:  # half a turn: the axis from E + I = 2 axis axis^T
        B = 0.5 * (E + np.eye(3))
        axis = B[:, int(np.argmax(np.diag(B)))]
        return angle * axis / np.linalg.norm(axis)
    return angle / math.sin(angle) * skew


@lru_cache(maxsize=32)
def reach_postures(m: Manipulator, handle_height: float) -> tuple[np.ndarray, np.ndarray]:
    """The arm's grasp postures along its reach band at ``handle_height`` [m]: distances r (K,)
    [m] from the arm's base axis (1 cm apart, increasing) and joint angles (K, 6) [rad] that hold
    the grip point at (r, 0, handle_height) of the arm-mount frame, gripper level and looking
    along the line of sight.

    Continuation in 1 cm steps outward and inward from 0.7 m, each IK warm-started from the last
    solution (so every posture is on the branch of ``READY``: elbow up, upper arm raised); a
    distance counts when the IK meets the pose to 1 mm / 10 mrad with the elbow at least
    ``ELBOW_MARGIN`` from straight and the wrist ``WRIST_CLEARANCE`` from the base axis.
    Raises ``ValueError`` when no distance is reachable at that height.
    """
    mx, my = m.mount_xy
    R_t = _target_rotation()

    def ok(r: float, q: np.ndarray) -> tuple[bool, np.ndarray]:
        target = np.array([mx + r, my, handle_height])
        q = _solve(m, q, target, R_t)
        p, R, wrist = grip_pose(m, q)
        good = (
            np.linalg.norm(p - target) < 1e-3
            and np.linalg.norm(_rotation_error(R_t, R)) < 2e-2
            and abs(math.sin(q[2])) >= math.sin(ELBOW_MARGIN)
            and math.hypot(wrist[0] - mx, wrist[1] - my) >= WRIST_CLEARANCE
        )
        return bool(good), q

    good, q0 = ok(0.7, np.array(READY, dtype=float))
    if not good:
        raise ValueError(f"the arm cannot hold a handle at {handle_height:g} m from 0.7 m away")
    sides: list[list[tuple[float, np.ndarray]]] = []
    for step in (0.01, -0.01):
        r, q, side = 0.7, q0, []
        while 0.05 < r < 3.0:
            good, q_next = ok(r + step, q)
            if not good:
                break
            r, q = r + step, q_next
            side.append((r, q))
        sides.append(side)
    rows = [*reversed(sides[1]), (0.7, q0), *sides[0]]
    return np.array([r for r, _ in rows]), np.array([q for _, q in rows])


def arm_reach(m: Manipulator, handle_height: float) -> tuple[float, float]:
    """Horizontal distances [m] from the arm's base axis at which the grip point can hold a
    handle at ``handle_height`` [m] with the gripper level and looking along the line of sight:
    the ends of :func:`reach_postures`."""
    r, _ = reach_postures(m, round(float(handle_height), 4))
    return (float(r[0]), float(r[-1]))


def reach_posture(
    m: Manipulator, handle_height: float, distance: float, bearing: float
) -> np.ndarray:
    """Joint angles (6,) [rad] of :func:`reach_postures` for a grip point ``distance`` [m] from
    the arm's base axis (clamped to the band) at ``bearing`` [rad] in the base frame: the
    posture the arm controller is drawn to while it reaches, so that the simulated arm holds the
    handle on the branch whose band the planner was given."""
    r, q = reach_postures(m, round(float(handle_height), 4))
    out = np.array([np.interp(distance, r, q[:, j]) for j in range(q.shape[1])])
    out[0] += bearing  # the pan axis is vertical: turning it turns the whole arm
    return out


def describe(preset: Preset, heights: tuple[float, ...] = (0.865, 0.95, 1.22)) -> str:
    """Every number of ``preset`` with its source, as ``doorway robots`` prints it."""
    m = preset.manipulator
    fp = ", ".join(f"[{x:g}, {y:g}]" for x, y in preset.footprint)
    reach = "; ".join(f"{h:g} m: [{lo:g}, {hi:g}]" for h in heights for lo, hi in [preset.reach(h)])
    lines = [
        f"{preset.name}: {preset.summary}",
        f"  drive          {preset.drive}",
        f"  footprint      {fp} m (base frame, x forward, y left)",
        f"  arm_mount      {preset.arm_mount} m, flange {m.mount_height:g} m above the floor",
        f"  arm_radius     {preset.arm_radius:g} m",
        f"  reach          by handle height {reach} m",
        f"  max_speed      {preset.max_speed:g} m/s",
        f"  max_turn_rate  {preset.max_turn_rate:g} rad/s",
        f"  max_door_rate  {preset.max_door_rate:g} rad/s",
        f"  safety_margin  {preset.safety_margin:g} m",
        "  sources:",
        *(f"    {k}: {v}" for k, v in preset.sources.items()),
    ]
    return "\n".join(lines)
