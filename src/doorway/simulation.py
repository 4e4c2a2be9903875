"""Simulation: execute a plan with the scene's robot in MuJoCo and measure how well it went.

The robot is the scene's (:func:`doorway.world.scene_manipulator`: its ``[robot]`` outline as the
base's collision shape, a UR10 at its ``arm_mount``).

The loop (paper Sec. 3), at the control rate:

1. localisation: the base pose from the simulator (optionally with Gaussian noise);
2. door angle measurement: the hinge joint;
3. base tracking: ``u, info = tracker.step(t, pose)`` (the NMPC tracker of
   :mod:`doorway.base_tracker` when installed, else :class:`FeedforwardTracker`), sent to the
   base's velocity actuators;
4. arm: Pink IK (:class:`~doorway.arm_controller.ArmController`) towards a target that depends
   on the phase, integrated into joint targets for the arm's position servos;
5. physics steps until the next control time.

Phases of the arm: *stowed* (ready posture) until ``pregrasp_time`` before the plan starts moving
the door; *reach*: the grip point goes to a pre-grasp pose ``standoff`` back from the handle and
then onto it; the grasp equality is switched on once the grip point is within
``grasp_distance`` of the handle (not before the door is due to move); *hold*: the IK aims at the
handle of the door angle ``measured + clip(planned - measured, +-max_door_lead)``, so the arm
pulls or pushes the door along the plan through the grasp, never faster than ``max_door_lead``
ahead of where it is; *release* when the plan stops moving the door: the grasp is switched off,
the gripper backs off and the arm tucks.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .arm_controller import ArmController, ArmSettings
from .exceptions import DoorwayError
from .feedforward_tracker import FeedforwardSettings, FeedforwardTracker
from .manipulator import READY, TUCKED
from .plan import Plan
from .reference import Reference
from .scene import Scene
from .world import World, WorldSettings

TRACKERS = ("auto", "mpc", "feedforward")


@dataclass(frozen=True)
class SimSettings:
    """How the plan is executed and judged."""

    control_rate_hz: float = 25.0  # [Hz] localisation, tracker, IK
    tracker: str = "auto"  # "mpc" (doorway.base_tracker), "feedforward", or "auto"
    tracker_rate_hz: float = 25.0  # [Hz] NMPC tracker re-solve rate (feedforward: control rate)
    tracker_horizon: int = 20  # [-] NMPC tracker horizon steps
    settle_time: float = 3.0  # [s] simulated after the plan's end
    pose_noise: float = 0.0  # [m] standard deviation of localisation noise on x and y
    heading_noise: float = 0.0  # [rad] standard deviation of localisation noise on the heading
    seed: int = 0  # [-] noise generator seed
    pregrasp_time: float = 3.0  # [s] before the door's first motion the arm starts reaching
    standoff: float = 0.10  # [m] pre-grasp distance back from the handle along the approach
    grasp_distance: float = 0.02  # [m] grip point to handle distance that closes the grasp
    max_door_lead: float = 0.15  # [rad] IK door target ahead of the measured door angle
    max_door_lag: float = 0.12  # [rad] door behind the plan by more: the plan clock waits
    max_pause: float = 20.0  # [s] most simulated time beyond the plan's end (plan clock waits)
    barrier_lookahead: float = 0.0  # [s] the IK's barriers see the panel this far ahead
    max_approach: float = 1.3  # [rad] largest turn of the grasp about the handle bar
    approach_rate: float = 1.0  # [rad/s] how fast the grasp may turn about the bar
    backoff_time: float = 1.0  # [s] after release, the gripper backs off before tucking
    regrasp: bool = True  # change to the other face's bar when the base passes the held face
    regrasp_face_distance: float = 0.05  # [m] base centre to the held face's plane that starts it
    regrasp_leg_time: float = 0.8  # [s] per leg of the move around the free edge
    regrasp_clearance: float = 0.15  # [m] gripper past the free edge while changing faces
    regrasp_timeout: float = 8.0  # [s] after the release, give up the regrasp after this long
    regrasp_brake_time: float = 0.4  # [s] least time the door is held still before release
    regrasp_brake_max: float = 1.5  # [s] release after this long even if the door still turns
    regrasp_door_rate: float = 0.01  # [rad/s] door rate below which it counts as still
    regrasp_approach: float | None = 0.8  # [rad] approach on the other bar; None: towards base
    open_fraction: float = 0.8  # [-] success: least final opening, as a fraction of the swing
    goal_tolerance: float = 0.15  # [m] success: final base position to the goal
    video_fps: float = 20.0  # [1/s]
    video_size: tuple[int, int] = (640, 480)  # [px] width, height
    world: WorldSettings = field(default_factory=WorldSettings)
    arm: ArmSettings = field(default_factory=ArmSettings)


@dataclass
class SimResult:
    """Metrics and time series of one run."""

    metrics: dict[str, Any]
    series: dict[str, np.ndarray]
    video: Path | None = None  # the video written during the run, if any

    @property
    def success(self) -> bool:
        return bool(self.metrics["success"])


def make_tracker(scene: Scene, plan: Plan, settings: SimSettings) -> tuple[Any, str]:
    """The base tracker named by ``settings.tracker`` and its name."""
    kind = settings.tracker
    if kind not in TRACKERS:
        raise DoorwayError(f"tracker {kind!r} is unknown; use one of {', '.join(TRACKERS)}")
    if kind in ("auto", "mpc"):
        try:
            from .base_tracker import BaseTracker, TrackerSettings
        except ImportError as exc:
            if kind == "mpc":
                raise DoorwayError(
                    f"the NMPC base tracker (doorway.base_tracker) is not available ({exc}); "
                    "use --tracker feedforward"
                ) from exc
        else:
            ts = TrackerSettings.from_scene(
                scene, rate_hz=settings.tracker_rate_hz, horizon=settings.tracker_horizon
            )
            return BaseTracker(plan, ts), "mpc"
    return FeedforwardTracker(plan, FeedforwardSettings(rate_hz=settings.control_rate_hz)), (
        "feedforward"
    )


class _ContactCounter:
    """Counts forbidden contacts (robot geom against environment geom) as episodes.

    An episode of a geom pair starts with its first contact and ends once the pair has been
    apart for ``gap`` seconds; the gripper on the handle is allowed.
    """

    def __init__(self, world: World, gap: float = 0.1) -> None:
        import mujoco

        m = world.model
        robot_root = m.body("base_link").id
        self.robot_geoms = frozenset(
            i for i in range(m.ngeom) if m.body_rootid[m.geom_bodyid[i]] == robot_root
        )
        self.allowed = {(g, h) for g in world.gripper_geoms for h in world.handle_geoms}
        self.gap = gap
        self.last_seen: dict[tuple[int, int], float] = {}
        self.open_event: dict[tuple[int, int], dict[str, Any]] = {}
        self.events: list[dict[str, Any]] = []

        def name(i: int) -> str:
            geom = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i)
            return geom or mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[i])

        self._name = name

    def update(self, data, t: float) -> None:
        for c in data.contact[: data.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            r1, r2 = g1 in self.robot_geoms, g2 in self.robot_geoms
            if r1 == r2 or c.dist > 0:
                continue
            pair = (g1, g2) if r1 else (g2, g1)
            if pair in self.allowed:
                continue
            last = self.last_seen.get(pair)
            if last is None or t - last > self.gap:
                event = {
                    "t_s": round(t, 3),
                    "robot": self._name(pair[0]),
                    "environment": self._name(pair[1]),
                    "duration_s": 0.0,
                    "penetration_m": 0.0,
                }
                self.events.append(event)
                self.open_event[pair] = event
            event = self.open_event[pair]
            event["duration_s"] = round(t - event["t_s"], 3)
            event["penetration_m"] = round(max(event["penetration_m"], float(-c.dist)), 4)
            self.last_seen[pair] = t


class _Regrasp:
    """The gripper's way from one handle bar to the other, around the panel's free edge.

    Legs (each ``regrasp_leg_time``): back off the held bar along its approach; out past the
    free edge on the held face's side; across to the other face's side, turning the gripper; to
    the pre-grasp pose of the other bar; onto the other bar. The plan clock and the base stand
    still meanwhile; the door stays where it is (hinge friction). The IK keeps the gripper off
    the panel on all legs but the last.
    """

    def __init__(self, approach: float, back: float, t: float, door: float, s: SimSettings) -> None:
        self.requested = t
        self.door = door  # [rad] panel angle at the request, held while braking
        self.start = math.inf  # set by begin() once the door stands still
        self.braking = True
        self.front_approach = approach
        self.back = back
        self.s = s
        self.leg = s.regrasp_leg_time
        self.standoff = s.standoff
        self.points: list[np.ndarray] = []
        self.rotations: list[np.ndarray] = []

    def begin(self, world: World, door: float, t: float) -> None:
        """Release done: lay out the way around the free edge from the current door angle."""
        s = self.s
        self.braking = False
        self.start = t
        p0, R0 = world.handle_pose(door, self.front_approach, 1)
        p4, R4 = world.handle_pose(door, self.back, -1)
        along = np.array([math.cos(door), math.sin(door), 0.0])
        out = _face_normal(world, door)
        edge = np.array([*world.scene.door.free_edge(door), p0[2]]) + along * s.regrasp_clearance
        clear = s.regrasp_clearance
        # off the held bar straight away from the face first (the fixed fingers stand for an
        # opened gripper: they pass through the bar, the gripper never collides with it)
        self.points = [
            p0,
            p0 + out * s.standoff,
            edge + out * clear,
            edge - out * clear,
            p4 - R4[:, 2] * s.standoff,
            p4,
        ]
        self.rotations = [R0, R0, R0, R4, R4, R4]

    def target(self, t: float, world: World, door: float) -> tuple[np.ndarray, np.ndarray]:
        """Target at time ``t``; the last two points follow the other bar at ``door``."""
        import pinocchio as pin

        p4, R4 = world.handle_pose(door, self.back, -1)
        self.points[-2:] = [p4 - R4[:, 2] * self.standoff, p4]
        self.rotations[-3:] = [R4, R4, R4]
        u = (t - self.start) / self.leg
        k = min(int(u), len(self.points) - 2)
        f = float(np.clip(u - k, 0.0, 1.0))
        p = (1 - f) * self.points[k] + f * self.points[k + 1]
        Ra, Rb = self.rotations[k], self.rotations[k + 1]
        R = Ra @ pin.exp3(f * pin.log3(Ra.T @ Rb))
        return p, R

    @property
    def legs(self) -> int:
        return len(self.points) - 1

    def around_edge(self, t: float) -> bool:
        """On the legs around the free edge (the gripper is then kept off the panel)."""
        return not self.braking and 1.0 <= (t - self.start) / self.leg < self.legs - 1

    def at_last_leg(self, t: float) -> bool:
        return not self.braking and (t - self.start) / self.leg >= self.legs - 1


def _face_normal(world: World, door: float) -> np.ndarray:
    """Outward normal of the start-side face (bar +1) at panel angle ``door``."""
    side = float(world.scene.start_side)
    return side * np.array([-math.sin(door), math.cos(door), 0.0])


def simulate(
    scene: Scene,
    plan: Plan,
    settings: SimSettings | None = None,
    *,
    video: Path | None = None,
    progress: bool = False,
    callback: Callable[[float, World], None] | None = None,
) -> SimResult:
    """Execute ``plan`` in ``scene``; with ``video`` (a path), render offscreen and write an MP4.

    ``callback(t, world)`` runs after every control period (the live viewer uses it).
    """
    import mujoco

    s = settings or SimSettings()
    if plan.drive != scene.robot.drive:
        raise DoorwayError(
            f"the plan is for a {plan.drive} base but the scene's [robot] drive is "
            f"{scene.robot.drive!r}; is this the plan of another scene?"
        )
    world = World(scene, s.world)
    m, d = world.model, world.data
    dt_ctrl = 1.0 / s.control_rate_hz
    substeps = max(1, round(dt_ctrl / m.opt.timestep))
    dt_ctrl = substeps * m.opt.timestep
    reference = Reference(plan)
    window = reference.door_motion_window()
    if window is None:
        raise DoorwayError("the plan never moves the door; nothing to execute")
    t_grasp, t_release = window
    tracker, tracker_name = make_tracker(scene, plan, s)
    tracker_period = 1.0 / (s.tracker_rate_hz if tracker_name == "mpc" else s.control_rate_hz)

    world.set_base_pose(scene.start.x, scene.start.y, scene.start.heading)
    world.set_arm_q(np.array(READY))
    mujoco.mj_forward(m, d)
    arm = ArmController(
        scene,
        dt_ctrl,
        s.arm,
        world.robot,
        wall_half_thickness=scene.wall_thickness / 2,
        panel_half_thickness=scene.door.thickness / 2,
    )
    rng = np.random.default_rng(s.seed)
    contacts = _ContactCounter(world)
    renderer, camera, writer = None, None, None
    if video is not None:
        import imageio.v2 as imageio

        renderer, camera = _make_renderer(world, s)
        Path(video).parent.mkdir(parents=True, exist_ok=True)
        writer = imageio.get_writer(
            video, fps=s.video_fps, codec="libx264", quality=7, macro_block_size=8
        )
    next_frame = 0.0

    t_end = plan.t[-1] + s.settle_time
    log: dict[str, list[float]] = {
        k: []
        for k in (
            "t",
            "x",
            "y",
            "theta",
            "x_ref",
            "y_ref",
            "theta_ref",
            "door",
            "door_ref",
            "ee_error",
            "grip_gap",
            "servo_error",
            "ik_error",
            "grasped",
            "u0",
            "u1",
            "u2",
        )
    }
    ik_times: list[float] = []
    tracker_times: list[float] = []
    ik_failures = tracker_failures = 0
    grasp_at = release_at = None
    max_ee_error = 0.0
    u: tuple[float, ...] = (0.0, 0.0) if plan.drive == "unicycle" else (0.0, 0.0, 0.0)
    next_tracker = 0.0
    approach = 0.0  # [rad] turn of the grasp about the handle bar (see World.handle_pose)
    wall0 = time.perf_counter()
    t_plan = 0.0  # [s] plan clock: stands still while the arm changes bars (regrasp)
    face = 1  # bar held or aimed at: +1 start-side face, -1 the other face
    regrasp: _Regrasp | None = None
    regrasps = 0
    regrasp_log: list[dict[str, float]] = []
    i = 0
    lagging = False  # the door is more than max_door_lag behind the plan: the clock waits
    while t_plan < t_end and i * dt_ctrl < t_end + s.max_pause:
        t = i * dt_ctrl
        i += 1
        # 1-2. measurements
        pose = world.base_pose()
        if s.pose_noise > 0 or s.heading_noise > 0:
            pose = pose + rng.normal(0.0, [s.pose_noise, s.pose_noise, s.heading_noise])
        door = world.door_angle()
        # 3. base tracker (stopped while the plan clock stands still)
        if regrasp is not None or lagging:
            u = (0.0,) * len(u)
        elif t_plan + 1e-9 >= next_tracker:
            u, info = tracker.step(t_plan, tuple(float(v) for v in pose))
            # the whole step where the tracker reports it, else its solve time
            tracker_times.append(float(getattr(info, "step_time_s", info.solve_time_s)))
            tracker_failures += 0 if info.success else 1
            next_tracker = t_plan + tracker_period
        if plan.drive == "unicycle":
            d.ctrl[world.drive_act] = (u[0], 0.0, u[1])
        else:
            d.ctrl[world.drive_act] = u
        # 4. arm: phase and target
        ref = reference.at(t_plan)
        panel_for_barrier = door
        if release_at is None and (t_plan >= t_release and grasp_at is not None):
            world.set_grasp(False)
            arm.sync(world.arm_q())
            release_at = t
            regrasp = None
        if release_at is not None:
            if t - release_at < s.backoff_time:
                p, R = world.handle_pose(door, approach, face)
                p = p - R[:, 2] * s.standoff * min(1.0, (t - release_at) / s.backoff_time)
                arm.set_ee_target(p, R)
            else:
                arm.set_posture(np.array(TUCKED))
                arm.set_ee_target(None)
        elif regrasp is not None and regrasp.braking:
            # follow the door without lead (it slows down on the hinge friction) so that it does
            # not coast into the gripper after the release
            arm.set_ee_target(*world.handle_pose(door, regrasp.front_approach, 1))
            still = abs(float(d.qvel[world.door_dof])) < s.regrasp_door_rate
            waited = t - regrasp.requested
            if waited >= s.regrasp_brake_time and (still or waited >= s.regrasp_brake_max):
                world.set_grasp(False)
                arm.sync(world.arm_q())
                regrasp.begin(world, door, t)
                regrasp_log.append(
                    {"requested_s": round(regrasp.requested, 3), "released_s": round(t, 3)}
                )
                face = -1  # aim at (and measure against) the other bar from now on
        elif regrasp is not None:
            target = regrasp.target(t, world, door)
            arm.set_ee_target(*target)
            if regrasp.at_last_leg(t):
                gap = float(np.linalg.norm(world.grip_position() - world.handle_position(face)))
                if gap < s.grasp_distance:
                    world.set_grasp(True, face)
                    regrasp_log[-1]["grasped_s"] = round(t, 3)
                    regrasp = None  # the plan clock runs on
                elif t - regrasp.start > s.regrasp_timeout:
                    regrasp_log[-1]["gave_up_s"] = round(t, 3)
                    regrasp = None  # give up; the run will show it
        elif grasp_at is not None:
            lead = float(np.clip(ref.door - door, -s.max_door_lead, s.max_door_lead))
            wanted = world.approach_angle(door + lead, pose, s.max_approach, face)
            step_max = s.approach_rate * dt_ctrl
            approach += float(np.clip(wanted - approach, -step_max, step_max))
            arm.set_ee_target(*world.handle_pose(door + lead, approach, face))
            panel_for_barrier = door + lead  # the barriers see the panel where it is going
            if not world.grasped:  # a regrasp that timed out: close as soon as it is there
                gap = float(np.linalg.norm(world.grip_position() - world.handle_position(face)))
                if gap < s.grasp_distance:
                    world.set_grasp(True, face)
            if (
                s.regrasp
                and face == 1
                and world.grasped
                and world.face_distance(door, pose) < s.regrasp_face_distance
            ):
                # the base is about to pass behind the held face: stop the door, then change to
                # the other bar
                back = (
                    world.approach_angle(door, pose, s.max_approach, -1)
                    if s.regrasp_approach is None
                    else s.regrasp_approach
                )
                regrasp = _Regrasp(approach, back, t, door, s)
                regrasps += 1
        elif t >= t_grasp - s.pregrasp_time:
            p, R = world.handle_pose(door)
            back = float(np.clip((t_grasp - t) / (0.5 * s.pregrasp_time), 0.0, 1.0))
            arm.set_ee_target(p - R[:, 2] * s.standoff * back, R)
            gap = float(np.linalg.norm(world.grip_position() - world.handle_position()))
            if t >= t_grasp - dt_ctrl and gap < s.grasp_distance:
                world.set_grasp(True)
                grasp_at = t
        # the plan clock runs unless the arm is changing bars or the door has fallen behind
        lagging = (
            world.grasped
            and release_at is None
            and abs(reference.at(t_plan).door - world.door_angle()) > s.max_door_lag
        )
        if regrasp is None and not lagging:
            t_plan += dt_ctrl
        keep_gripper_off = regrasp is not None and regrasp.around_edge(t)
        step = arm.step(pose, panel_for_barrier, gripper_off_panel=keep_gripper_off)
        ik_grip = arm.grip_pose()[0]
        target = arm.target_position if arm.reaching else None
        ik_error = float("nan") if target is None else float(np.linalg.norm(ik_grip - target))
        ik_times.append(step.solve_time_s)
        ik_failures += 0 if step.ok else 1
        d.ctrl[world.arm_act] = step.q_arm
        # 5. physics
        for _ in range(substeps):
            mujoco.mj_step(m, d)
            if d.ncon:
                contacts.update(d, float(d.time))
        gap = float(np.linalg.norm(world.grip_position() - world.handle_position(face)))
        if world.grasped:
            max_ee_error = max(max_ee_error, gap)
        ee_err = gap if world.grasped else float("nan")
        true_pose = world.base_pose()
        for k, v in (
            ("t", float(d.time)),
            ("x", true_pose[0]),
            ("y", true_pose[1]),
            ("theta", true_pose[2]),
            ("x_ref", ref.x),
            ("y_ref", ref.y),
            ("theta_ref", ref.theta),
            ("door", world.door_angle()),
            ("door_ref", ref.door),
            ("ee_error", ee_err),
            ("grip_gap", gap),
            ("servo_error", float(np.linalg.norm(world.grip_position() - ik_grip))),
            ("ik_error", ik_error),
            ("grasped", float(world.grasped)),
            ("u0", u[0]),
            ("u1", u[1]),
            ("u2", u[2] if len(u) > 2 else 0.0),
        ):
            log[k].append(float(v))
        if renderer is not None and d.time + 1e-9 >= next_frame:
            renderer.update_scene(d, camera)
            writer.append_data(renderer.render())
            next_frame += 1.0 / s.video_fps
        if callback is not None:
            callback(float(d.time), world)
        if progress and i % int(s.control_rate_hz * 5) == 0:
            print(
                f"  t = {t:5.1f} s  door {math.degrees(door - scene.door.closed_angle):+6.1f} deg"
            )
    wall = time.perf_counter() - wall0
    if renderer is not None:
        renderer.close()
        writer.close()

    series = {k: np.asarray(v) for k, v in log.items()}
    metrics = _metrics(scene, plan, s, world, series, contacts, max_ee_error)
    metrics.update(
        {
            "solver_failures": ik_failures + tracker_failures,
            "ik_failures": ik_failures,
            "tracker_failures": tracker_failures,
            "tracker": tracker_name,
            "sim_time_s": round(float(d.time), 4),
            "wall_time_s": round(wall, 4),
            "real_time_factor": round(float(d.time) / wall, 2) if wall > 0 else None,
            "video": video is not None,
            "control_rate_hz": 1.0 / dt_ctrl,
            "ik_time_ms_mean": round(1e3 * float(np.mean(ik_times)), 4),
            "ik_time_ms_p95": round(1e3 * float(np.percentile(ik_times, 95)), 4),
            "tracker_time_ms_mean": round(1e3 * float(np.mean(tracker_times)), 4),
            "tracker_time_ms_max": round(1e3 * float(np.max(tracker_times)), 4),
            "grasp_time_s": None if grasp_at is None else round(grasp_at, 3),
            "release_time_s": None if release_at is None else round(release_at, 3),
            "planned_door_window_s": [round(t_grasp, 3), round(t_release, 3)],
            "regrasps": regrasps,
            "regrasp_events": regrasp_log,
            "paused_s": round(float(d.time) - t_plan, 3),
        }
    )
    metrics["success"] = bool(
        metrics["door_opened"]
        and metrics["goal_error_m"] <= s.goal_tolerance
        and metrics["collisions"] == 0
        and grasp_at is not None
    )
    return SimResult(metrics, series, None if video is None else Path(video))


def _metrics(
    scene: Scene,
    plan: Plan,
    s: SimSettings,
    world: World,
    series: dict[str, np.ndarray],
    contacts: _ContactCounter,
    max_ee_error: float,
) -> dict[str, Any]:
    door = scene.door
    opening = (series["door"][-1] - door.closed_angle) * math.copysign(1.0, door.swing)
    pos = np.column_stack([series["x"], series["y"]])
    ref = np.column_stack([series["x_ref"], series["y_ref"]])
    during = series["t"] <= plan.t[-1]
    base_err = np.linalg.norm(pos - ref, axis=1)
    goal_err = float(np.hypot(pos[-1, 0] - scene.goal.x, pos[-1, 1] - scene.goal.y))
    heading_err = (series["theta"][-1] - scene.goal.heading + math.pi) % (2 * math.pi) - math.pi
    return {
        "scene": scene.name,
        "door_type": scene.door_type,
        "drive": scene.robot.drive,
        "final_door_angle_deg": round(math.degrees(opening), 3),
        "door_swing_deg": round(math.degrees(abs(door.swing)), 3),
        "door_opened": bool(opening >= s.open_fraction * abs(door.swing)),
        "goal_error_m": round(goal_err, 4),
        "goal_heading_error_deg": round(math.degrees(abs(heading_err)), 3),
        "max_base_error_m": round(float(np.max(base_err[during])), 4),
        "mean_base_error_m": round(float(np.mean(base_err[during])), 4),
        "max_ee_error_m": round(max_ee_error, 4),
        "collisions": len(contacts.events),
        "collision_events": contacts.events[:20],
    }


def _make_renderer(world: World, s: SimSettings):
    import mujoco

    width, height = s.video_size
    try:
        renderer = mujoco.Renderer(world.model, height, width)
    except Exception as exc:  # no GL context: say how to get one
        raise DoorwayError(
            f"cannot render offscreen ({exc}); set MUJOCO_GL=egl (or osmesa with libosmesa6 "
            "installed), or run without video (--no-video)"
        ) from exc
    scene = world.scene
    door = scene.door
    centre = np.array(door.hinge) + 0.5 * door.width * np.array(door.direction(door.closed_angle))
    toward_start = np.array(door.normal) * scene.start_side
    camera = mujoco.MjvCamera()
    camera.lookat[:] = (*centre, 0.6)
    camera.distance = 6.0
    # look from the start side, 35 degrees off the wall normal, towards the door
    view = -toward_start
    camera.azimuth = math.degrees(math.atan2(view[1], view[0])) + 40.0
    camera.elevation = -52.0
    return renderer, camera


def write_outputs(result: SimResult, scene: Scene, out_dir: Path) -> list[Path]:
    """Write metrics.json and tracking.png into ``out_dir`` (the video is written by the run)."""
    import json

    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    path = out_dir / "metrics.json"
    path.write_text(json.dumps(result.metrics, indent=1) + "\n", encoding="utf-8")
    written.append(path)
    path = out_dir / "tracking.png"
    plot_tracking(result, scene, path)
    written.append(path)
    if result.video is not None:
        written.append(result.video)
    return written


def plot_tracking(result: SimResult, scene: Scene, path: Path) -> None:
    """Top view of planned and executed base paths, and tracking errors over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sr = result.series
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    ax = axes[0]
    for a, b in scene.wall_segments:
        ax.plot([a[0], b[0]], [a[1], b[1]], color="0.3", lw=4)
    door = scene.door
    for ang, alpha in ((door.closed_angle, 0.3), (sr["door"][-1], 1.0)):
        e = door.free_edge(ang)
        ax.plot(
            [door.hinge[0], e[0]], [door.hinge[1], e[1]], color="saddlebrown", lw=3, alpha=alpha
        )
    for o in scene.obstacles:
        ax.add_patch(plt.Circle(o.center, o.radius, color="0.5"))
    ax.plot(sr["x_ref"], sr["y_ref"], "--", color="tab:blue", label="plan")
    ax.plot(sr["x"], sr["y"], color="tab:orange", label="executed")
    ax.plot(scene.goal.x, scene.goal.y, "k*", ms=10, label="goal")
    ax.set_aspect("equal")
    # frame the paths and the door, not the whole (long) wall
    xs = np.concatenate([sr["x"], sr["x_ref"], [door.hinge[0], scene.goal.x]])
    ys = np.concatenate([sr["y"], sr["y_ref"], [door.hinge[1], scene.goal.y]])
    pad = door.width
    ax.set_xlim(xs.min() - pad, xs.max() + pad)
    ax.set_ylim(ys.min() - pad, ys.max() + pad)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"{scene.name}: base path")
    ax = axes[1]
    err = np.hypot(sr["x"] - sr["x_ref"], sr["y"] - sr["y_ref"])
    ax.plot(sr["t"], err, label="base position error [m]")
    ax.plot(sr["t"], sr["ee_error"], label="grip to handle (grasped) [m]")
    ax.set_xlabel("t [s]")
    ax.legend(fontsize=8)
    ax.set_title("tracking errors")
    ax = axes[2]
    sign = math.copysign(1.0, door.swing)
    ax.plot(sr["t"], np.degrees((sr["door_ref"] - door.closed_angle) * sign), "--", label="plan")
    ax.plot(sr["t"], np.degrees((sr["door"] - door.closed_angle) * sign), label="executed")
    ax.fill_between(sr["t"], 0, 1, where=sr["grasped"] > 0.5, color="tab:green", alpha=0.15,
                    transform=ax.get_xaxis_transform(), label="grasped")  # fmt: skip
    ax.set_xlabel("t [s]")
    ax.set_ylabel("door opening [deg]")
    ax.legend(fontsize=8)
    ax.set_title("door")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
