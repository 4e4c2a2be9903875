"""Simulation: execute a plan with the scene's robot in MuJoCo and measure how well it went.

The robot is the scene's (:func:`doorway.world.scene_manipulator`: its ``[robot]`` outline as the
base's collision shape, a UR10 at its ``arm_mount``).

The loop (paper Sec. 3), at the control rate:

1. localisation: the base pose from the simulator (with the noise of ``settings.faults``),
   fused with the wheels' odometry (``SimSettings.pose_filter``);
2. door angle measurement: the hinge joint;
3. base tracking: ``u, info = tracker.step(t, pose)`` (a :class:`~doorway.tracker.Tracker`: the
   NMPC tracker of :mod:`doorway.base_tracker` when installed, else
   :class:`FeedforwardTracker`), sent to the base's velocity actuators;
4. supervisor (:class:`~doorway.supervisor.Supervisor`): the arm's phase decides the grip
   target, the grasp equality and whether the plan clock runs;
5. arm: Pink IK (:class:`~doorway.arm_controller.ArmController`) towards that target,
   integrated into joint targets for the arm's position servos;
6. physics steps until the next control time (the commands ``faults.delay`` periods late, the
   base's scaled by ``1 - faults.wheel_slip``; a grasp that carries more than
   ``faults.slip_force`` breaks).

The world MuJoCo simulates is ``settings.faults.world_scene(scene)`` (:mod:`doorway.faults`: a
hinge, handle or door elsewhere or otherwise than the scene says); the planner, the supervisor
and the IK know only ``scene``.

Phases of the arm (:class:`~doorway.supervisor.Phase`): *ready* (stowed) until ``pregrasp_time``
before the plan starts moving the door; *approach* and *grasp*: the grip point goes to a
pre-grasp pose ``standoff`` back from the handle and then onto it; the grasp equality is
switched on once the grip point is within ``grasp_distance`` of the handle (not before the door
is due to move); *hold*: the IK aims at the handle of the door angle
``measured + clip(planned - measured, +-max_door_lead)``, so the arm pulls or pushes the door
along the plan through the grasp, never faster than ``max_door_lead`` ahead of where it is;
*brake* and *regrasp* (pull doors): the bar change on a paused plan clock; *release* when the
plan stops moving the door and the held door has stopped (``release_door_rate``, at most
``release_brake_max`` later): the grasp is switched off and the gripper backs off; *exit*: the
arm tucks.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .arm_controller import ArmController, ArmSettings
from .compliance import ComplianceSettings, HoldCompliance
from .exceptions import DoorwayError
from .faults import Faults
from .feedforward_tracker import FeedforwardSettings, FeedforwardTracker
from .kinematics import arc_displacement, body_velocity
from .latency import LatencyEstimator, LatencySettings
from .plan import Plan
from .planning.formulation import REACH_TIME
from .planning.replan import Replanner, ReplanSettings, replannable
from .reference import Reference, ReferencePoint
from .robots import stowed_posture
from .scene import Scene
from .supervisor import Command, Phase, Supervisor
from .tracker import Tracker
from .world import World, WorldSettings

TRACKERS = ("auto", "mpc", "feedforward")
NMPC_SOLVERS = ("rti", "fatrop", "ipopt")  # SimSettings.tracker_solver (base_tracker's own)
MAX_LATENCY = 50  # [control periods] the largest SimSettings.latency (as a delay fault's)


@dataclass(frozen=True)
class SimSettings:
    """How the plan is executed and judged."""

    control_rate_hz: float = 25.0  # [Hz] localisation, tracker, IK
    tracker: str = "auto"  # "mpc" (doorway.base_tracker), "feedforward", or "auto"
    tracker_rate_hz: float = 25.0  # [Hz] NMPC tracker re-solve rate (feedforward: control rate)
    tracker_horizon: int = 20  # [-] NMPC tracker horizon steps
    tracker_solver: str = "rti"  # the NMPC's (doorway.base_tracker.TRACKER_SOLVERS): "rti",
    # one Gauss-Newton QP per tick (the real-time iteration), its QP's data compiled once per
    # machine when there is a C compiler; "fatrop" or "ipopt", the NLP solved each tick.
    # 2026-12-25, the seven Husky examples side by side: tracker step 0.38-0.46 ms against
    # Fatrop's 0.83-1.16, real-time factor 24-33 against 15-22, the same runs' base errors
    settle_time: float = 3.0  # [s] simulated after the plan's end
    faults: Faults = field(default_factory=Faults)  # doorway.faults: noise, hinge error, ...
    pose_filter: float = 0.7  # [-] the measured pose is fused with the wheels' odometry (a
    # complementary filter, as robots fuse localisation with odometry): each period the pose
    # odometry predicts moves 1 - pose_filter of the way to the measured one; 0: the raw pose.
    # bench --simulate --n 30 --seed 0, noise=0.02,0.035: 17/30 raw, 30/30 at 0.7, 0.8, 0.9;
    # wheel_slip=0.1 / 0.2 (the odometry over-reads): 30 / 30 raw and at 0.7, 30 / 29 at 0.8,
    # 28 / 20 at 0.9
    max_slips: int = 3  # [-] grasps again after this many slips (faults.slip_force), then gives up
    slip_settle: float = 0.2  # [s] after the grasp closes, a slip is not judged: the equality
    # pulls the bar into the gripper (husky-pull: 732 N on the first 2 ms step, 205 N at most
    # over the next 0.16 s, 61 N median after), which is no load a real gripper would feel
    pregrasp_time: float = REACH_TIME  # [s] before the door's first motion the arm starts
    # reaching (the planner's REACH_TIME: robust plans never move the door earlier)
    standoff: float = 0.10  # [m] pre-grasp distance back from the handle along the approach
    sense_handle: bool = True  # at the standoff the hand's camera locates the bar it grasps
    handle_sensing_noise: float = 0.003  # [m] sigma per axis of that handle detection
    grasp_distance: float = 0.02  # [m] grip point to handle distance that closes the grasp
    grasp_wait: float = 2.0  # [s] a grasp not closed at its planned time holds the plan clock
    # (the base stands where the plan has it grasp) this long at most; then the plan goes on
    # and the grasp closes when the hand gets there. Until 2026-12-24 the clock never waited:
    # under a 2-period delay the hand of seed-0 scene-0035 of bench --simulate was 3 cm short
    # at the grasp, the pull backed the base away from the bar, and its disc hit the shut
    # panel at 19.3 s. (Giving up after the wait lost scene-0004 under a hinge error, whose
    # hand reached the real bar only once the base had moved on.)
    push_depth: float = 0.01  # [m] a push's grip target lies this far into the pushed face
    max_door_lead: float = 0.15  # [rad] IK door target ahead of the measured door angle
    max_door_lag: float = 0.12  # [rad] door behind the plan by more: the plan clock waits
    max_pause: float = 20.0  # [s] most simulated time beyond the plan's end (plan clock waits)
    ik_lookahead: float = 2.0  # [control periods] while reaching, the IK solves for the base
    # pose this far ahead: the IK closes part of the grip's error each period (the posture task
    # pulls too), so one period left it 2.2 cm behind a base driving 0.3 m/s and turning
    # 0.45 rad/s, and the grasp (2 cm) never closed (seed 2 scene-0076 of bench --simulate)
    hold_lookahead: float = 1.0  # [control periods] the same while it holds the handle: aimed
    # at the measured pose, the arm's targets lag the moving base and the grasp carries the
    # difference (husky-pull's grasp force at p95: 135 N with none, 80 N with one period, 35 N
    # with two). Two lag the held door 3-5 deg behind the plan (the base is aimed ahead, the
    # handle is not), and scene-0027 of bench --simulate --n 100 --seed 0 (a push) then grazed
    # the panel with the base: 99/100 with two, 100/100 with one or none
    hold: ComplianceSettings = field(default_factory=ComplianceSettings)  # the held hand gives
    # way to the hinge's reaction along the panel and the vertical (doorway.compliance)
    max_approach: float = 1.0  # [rad] largest turn of the grasp about the handle bar (turned
    # further, the wrist's offset swings the wrist 1 link into a panel pulled towards the arm)
    approach_rate: float = 1.0  # [rad/s] how fast the grasp may turn about the bar
    backoff_time: float = 1.0  # [s] after release, the gripper backs off before tucking
    closer_backoff_time: float = 0.5  # [s] the same where the door has a closer (the scene's
    # or a closer fault's, as the planner knows it): the released panel swings at the hand, and
    # over 1 s it caught a finger or the forearm in 3 of the 88 pushes of bench --simulate
    # --n 200 --seed 0 --faults closer=5
    regrasp: bool = True  # change to the other face's bar when the base passes the held face
    regrasp_face_distance: float = 0.05  # [m] base centre to the held face's plane that starts it
    regrasp_leg_time: float = 0.8  # [s] per leg of the move around the free edge
    regrasp_clearance: float = 0.15  # [m] gripper past the free edge while changing faces
    give_up_time: float = 3.0  # [s] a run that gave up (the grasp slipped too often) ends this
    # long after: the plan clock and the base stand still, the arm lets go and stows
    regrasp_timeout: float = 8.0  # [s] after the release, give up the regrasp after this long
    regrasp_brake_time: float = 0.4  # [s] least time the door is held still before release
    regrasp_brake_max: float = 1.5  # [s] release after this long even if the door still turns
    regrasp_door_rate: float = 0.01  # [rad/s] door rate below which it counts as still
    release_door_rate: float = 0.05  # [rad/s] a held handle is let go once the door turns slower
    release_brake_max: float = 0.6  # [s] ... or this long after the plan let go of it
    regrasp_approach: float | None = 0.8  # [rad] approach on the other bar; None: towards base
    open_fraction: float = 0.8  # [-] success: least final opening, as a fraction of the swing
    goal_tolerance: float = 0.15  # [m] success: final base position to the goal
    video_fps: float = 20.0  # [1/s]
    video_size: tuple[int, int] = (640, 480)  # [px] width, height
    world: WorldSettings = field(default_factory=WorldSettings)
    arm: ArmSettings = field(default_factory=ArmSettings)
    latency: int = 0  # [control periods] the command latency the executor knows: the tracker
    # and the IK aim at the base pose that the commands already on their way will have made
    latency_estimation: LatencySettings | None = None  # estimate the latency online instead
    # (doorway.latency), from ``latency`` on: which delay of the commands sent best explains
    # the base motion the wheel encoders measured
    replan: bool = True  # re-solve the rest of the plan from the measured state
    # (doorway.planning.replan) at replanning.period, each new plan verified before it is taken
    replanning: ReplanSettings = field(default_factory=ReplanSettings)


@dataclass
class SimResult:
    """Metrics and time series of one run."""

    metrics: dict[str, Any]
    series: dict[str, np.ndarray]
    video: Path | None = None  # the video written during the run, if any

    @property
    def success(self) -> bool:
        return bool(self.metrics["success"])


def make_tracker(scene: Scene, plan: Plan, settings: SimSettings) -> Tracker:
    """The base tracker named by ``settings.tracker`` (its ``name`` says which one it is)."""
    kind = settings.tracker
    if kind not in TRACKERS:
        raise DoorwayError(f"tracker {kind!r} is unknown; use one of {', '.join(TRACKERS)}")
    if settings.tracker_solver not in NMPC_SOLVERS:
        raise DoorwayError(
            f"SimSettings.tracker_solver = {settings.tracker_solver!r} is unknown; use one of "
            f"{', '.join(NMPC_SOLVERS)}"
        )
    if kind in ("auto", "mpc"):
        try:
            from . import base_tracker  # noqa: F401 (the NMPC needs CasADi)
        except ImportError as exc:
            if kind == "mpc":
                raise DoorwayError(
                    f"the NMPC base tracker (doorway.base_tracker) is not available ({exc}); "
                    "use --tracker feedforward"
                ) from exc
        else:
            return _nmpc(scene, plan, settings)
    return FeedforwardTracker(plan, FeedforwardSettings(rate_hz=settings.control_rate_hz))


def _nmpc(scene: Scene, plan: Plan, settings: SimSettings) -> Tracker:
    """The NMPC tracker with ``settings.tracker_solver``; the real-time iteration's QP data
    compiled when there is a C compiler (the NLP solvers' would compile at every build), and
    evaluated by CasADi's virtual machine if that compile fails (with a warning)."""
    from .base_tracker import BaseTracker, TrackerCompileError, TrackerSettings
    from .planning.codegen import compiler

    solver = settings.tracker_solver
    ts = TrackerSettings.from_scene(
        scene,
        rate_hz=settings.tracker_rate_hz,
        horizon=settings.tracker_horizon,
        solver=solver,
        jit=solver == "rti" and compiler() is not None,
    )
    try:
        return BaseTracker(plan, ts)
    except TrackerCompileError as exc:
        print(f"doorway: warning: {exc}; the tracker runs uncompiled", file=sys.stderr)
        return BaseTracker(plan, replace(ts, jit=False))


class _ContactCounter:
    """Counts forbidden contacts (robot geom against environment geom) as episodes.

    An episode of a geom pair starts with its first contact and ends once the pair has been
    apart for ``gap`` seconds; the gripper on the handle is allowed, and on the panel while the
    plan pushes it and the hand backs off it (``update(..., pushing=True)``).
    """

    def __init__(self, world: World, gap: float = 0.1) -> None:
        import mujoco

        m = world.model
        robot_root = m.body("base_link").id
        self.robot_geoms = frozenset(
            i for i in range(m.ngeom) if m.body_rootid[m.geom_bodyid[i]] == robot_root
        )
        self.allowed = {(g, h) for g in world.gripper_geoms for h in world.handle_geoms}
        self.pushed = {(g, world.panel_geom) for g in world.gripper_geoms}
        self.pushes_touched: set[int] = set()  # schedule indices of pushes the hand touched
        self.gap = gap
        self.last_seen: dict[tuple[int, int], float] = {}
        self.open_event: dict[tuple[int, int], dict[str, Any]] = {}
        self.events: list[dict[str, Any]] = []

        def name(i: int) -> str:
            geom = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i)
            return geom or mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[i])

        self._name = name

    def update(self, data, t: float, pushing: bool = False, push_index: int | None = None) -> None:
        for c in data.contact[: data.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            r1, r2 = g1 in self.robot_geoms, g2 in self.robot_geoms
            if r1 == r2 or c.dist > 0:
                continue
            pair = (g1, g2) if r1 else (g2, g1)
            if pushing and pair in self.pushed:
                if push_index is not None:
                    self.pushes_touched.add(push_index)
                continue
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


# the logged time series, one value per control step (SimResult.series)
SERIES = (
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
    s = settings or SimSettings()
    if not 0 <= s.latency <= MAX_LATENCY:
        raise DoorwayError(
            f"SimSettings.latency = {s.latency}: give the command latency the executor "
            f"compensates in control periods, 0 to {MAX_LATENCY}"
        )
    e = s.latency_estimation
    if e is not None and not s.latency <= e.max_periods <= MAX_LATENCY:
        raise DoorwayError(
            f"SimSettings.latency_estimation.max_periods = {e.max_periods}: the largest "
            f"latency estimated must be in [SimSettings.latency = {s.latency}, {MAX_LATENCY}] "
            "control periods"
        )
    if plan.drive != scene.robot.drive:
        raise DoorwayError(
            f"the plan is for a {plan.drive} base but the scene's [robot] drive is "
            f"{scene.robot.drive!r}; is this the plan of another scene?"
        )
    run = _Run(scene, plan, s)
    frames = None if video is None else _Video(run.world, s, Path(video))
    wall0 = time.perf_counter()
    try:
        i = 0
        while run.supervisor.plan_time < run.t_end and i * run.dt < run.t_end + s.max_pause:
            t = i * run.dt
            stopped = run.supervisor.stopped_at
            if stopped is not None and t > stopped + s.give_up_time:
                break
            i += 1
            door = run.step(t)
            if frames is not None:
                frames.capture(run.world.data)
            if callback is not None:
                callback(float(run.world.data.time), run.world)
            if progress and i % int(s.control_rate_hz * 5) == 0:
                opened = math.degrees(door - scene.door.closed_angle)
                print(f"  t = {t:5.1f} s  door {opened:+6.1f} deg")
        wall = time.perf_counter() - wall0
    finally:
        if frames is not None:
            frames.close()
    return run.result(wall, video)


class _Run:
    """One execution at the control rate: measurements, base tracker, supervisor, IK, physics.

    The supervisor (:mod:`doorway.supervisor`) decides the arm's target, the grasp and the plan
    clock; this class steps everything else and logs.
    """

    def __init__(self, scene: Scene, plan: Plan, s: SimSettings) -> None:
        import mujoco

        self.scene, self.plan, self.s = scene, plan, s
        self.current = plan  # the plan being executed: ``plan``, or the last accepted replan
        self.replan_mode = "on" if s.replan else "off"  # "off (why)" for a plan it cannot take
        self.replanner: Replanner | None = None
        if s.replan:
            why = replannable(scene, plan)
            if why:
                self.replan_mode = f"off ({why})"
            else:
                self.replanner = Replanner(scene, plan, s.replanning)
        self.world = world = World(scene, s.world, physics=s.faults.world_scene(scene))
        m = world.model
        self.substeps = max(1, round(1.0 / s.control_rate_hz / m.opt.timestep))
        self.dt = self.substeps * m.opt.timestep  # [s] control period, whole physics steps
        self.reference = Reference(plan)
        window = self.reference.door_motion_window()
        if window is None:
            raise DoorwayError("the plan never moves the door; nothing to execute")
        self.window = _grasp_window(plan, window)
        self.tracker = make_tracker(scene, plan, s)
        self.tracker_period = 1.0 / self.tracker.rate_hz  # [s] of plan time
        world.set_base_pose(scene.start.x, scene.start.y, scene.start.heading)
        stowed = stowed_posture(world.robot)  # STOWED, turned over the base if it stands out
        world.set_arm_q(stowed)
        mujoco.mj_forward(m, world.data)
        self._mj_step = mujoco.mj_step
        self.q_arm = np.array(stowed, dtype=float)  # the arm's joint targets [rad]
        self.arm = ArmController(
            scene,
            self.dt,
            s.arm,
            world.robot,
            wall_half_thickness=scene.wall_thickness / 2,
            panel_half_thickness=scene.door.thickness / 2,
            q_arm=stowed,
        )
        self.compliance = HoldCompliance(s.hold, self.dt)
        self.rng = np.random.default_rng([s.faults.seed, 0])
        # the commands on their way to the actuators (faults.delay control periods long)
        self.pending: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        # the grasp equalities' states as the supervisor last commanded them (the gripper's
        # command is delayed with the others; a slip breaks the grasp at once)
        self.grasp_ids = np.array(sorted(world.grasp_eqs.values()), dtype=int)
        self.grasp_wanted = world.data.eq_active[self.grasp_ids].copy()
        self.sent: list[np.ndarray] = []  # the last base commands sent (body frame), as many
        # as the latency compensated can be
        self.latency = s.latency  # [control periods] compensated: known, or estimated online
        self.estimator = (
            None
            if s.latency_estimation is None
            else LatencyEstimator(s.latency_estimation, prior=s.latency)
        )
        self.encoders = np.zeros(3)  # [m/s, m/s, rad/s] body-frame velocity over the last period
        self.slips: list[float] = []  # [s] times the grasp slipped (faults.slip_force)
        self.grasp_forces: list[float] = []  # [N] the grasp's force at each held control step
        self.contacts = _ContactCounter(world)
        closer = s.faults.planned_scene(scene).door.closer_stiffness > 0  # as the planner knows
        # releasing a grasp restarts the IK's integration from the measured joints, so that the
        # servos do not spring back by what the grasp held them off their targets
        self.supervisor = Supervisor(
            world,
            self.window,
            self.dt,
            replace(s, backoff_time=min(s.backoff_time, s.closer_backoff_time)) if closer else s,
            on_release=lambda: self.arm.sync(world.arm_q()),
            stowed=stowed,
        )
        self.t_end = plan.t[-1] + s.settle_time
        self.log: dict[str, list[float]] = {k: [] for k in SERIES}
        self.u: Sequence[float] = (0.0, 0.0) if plan.drive == "unicycle" else (0.0, 0.0, 0.0)
        self.next_tracker = 0.0  # [s] plan time of the tracker's next step
        self.ik_times: list[float] = []
        self.tracker_times: list[float] = []
        self.ik_failures = self.tracker_failures = 0
        self.max_ee_error = 0.0
        self.held_since: float | None = None  # [s] simulated time the grasp last closed
        self.estimate: np.ndarray | None = None  # the fused base pose (x, y, theta)
        self.odometry = np.zeros(3)  # the true base pose a period ago (the encoders' origin)

    def step(self, t: float) -> float:
        """One control period from simulated time ``t``; returns the measured door angle."""
        s, world = self.s, self.world
        # 1-2. measurements
        pose = world.base_pose()
        f = s.faults
        if f.noise_position > 0 or f.noise_heading > 0:
            sigma = [f.noise_position, f.noise_position, f.noise_heading]
            pose = pose + self.rng.normal(0.0, sigma)
        pose = self._fuse(pose)
        door = self._measured_door()
        self._replan(pose, door)
        # 3. base tracker, on the plan clock, for where the base will be when this command arrives
        on_the_way = self.sent[-self.latency :] if self.latency else []
        predicted = predict_base(pose, on_the_way, self.dt)  # the commands on their way
        self._drive(predicted)
        # 4. supervisor: phase, grasp, plan clock
        ref = self.reference.at(self.supervisor.plan_time)
        command = self._supervise(t, pose, door, ref.door)
        # 5. the arm's IK, while it reaches, for the base where it will be ik_lookahead periods
        # on (odometry): aimed at the measured pose, the grip point lags a moving base by a
        # period's motion and more. While it holds the handle, hold_lookahead periods: the
        # grasp carries what the arm's targets lag; none while it pushes (the push's point
        # would run ahead of the plan: 4 deg instead of 2.6 at the end of a push)
        if command.pushing:
            lookahead = 0.0
        elif world.grasped:
            lookahead = s.hold_lookahead
        else:
            lookahead = s.ik_lookahead
        ahead = predicted + lookahead * self.dt * world.base_velocity()
        ik_grip, ik_error = self._arm(command, ahead, door)
        self._actuate()
        # 6. physics until the next control time
        m, d = world.model, world.data
        if not world.grasped:
            self.held_since = None
        elif self.held_since is None:
            self.held_since = t
        load, judged = 0.0, f.slip_force > 0  # [N] the grasp's mean force over the period
        for _ in range(self.substeps):
            self._mj_step(m, d)
            if d.ncon:
                sup = self.supervisor
                self.contacts.update(d, float(d.time), sup.on_the_face, sup.push_index)
            if judged and world.grasped:
                load += world.grasp_force() / self.substeps
        if world.grasped:
            self.grasp_forces.append(world.grasp_force())
            self._slip(load, float(d.time))
        self._record(ref, ik_grip, ik_error)
        return door

    def _replan(self, pose: np.ndarray, door: float) -> None:
        """When one is due, re-solve the rest of the plan from the measured ``pose`` and
        ``door`` angle; a verified new plan replaces the one the tracker and the IK follow (the
        supervisor's schedule stays: a replan moves the door only inside it)."""
        rp, clock = self.replanner, self.supervisor
        if rp is None or (clock.paused and not clock.waiting_for_door):
            return  # a bar change, a slip or a give-up: the plan waits (a lagging door: replan)
        if not rp.due(clock.plan_time, pose, self.reference, door):
            return
        new = rp.solve(clock.plan_time, self.current, tuple(float(v) for v in pose), door)
        if new is not None:
            self.current = new
            self.reference = Reference(new)
            self.tracker.set_plan(new)

    def _replan_metrics(self) -> dict[str, Any]:
        log = self.replanner.log if self.replanner is not None else []
        return _replan_metrics_of(log, self.replan_mode)

    def _fuse(self, measured: np.ndarray) -> np.ndarray:
        """The base pose the tracker and the IK use: the last estimate moved on by the wheels'
        odometry over the period, then ``1 - pose_filter`` of the way to the ``measured`` pose.
        The odometry is the base's true displacement (ideal encoders), over-read by a
        ``wheel_slip`` fault as wheels that turn as commanded while the base slips would. With
        white localisation noise the estimate keeps sqrt((1 - a) / (1 + a)) of its sigma
        (a = 0.7: 0.42); without noise or slip it is the true pose."""
        a = self.s.pose_filter
        true = self.world.base_pose()
        first = self.estimate is None  # the encoders count from the first call on
        moved = (true - self.odometry) / (1.0 - self.s.faults.wheel_slip)
        if first or a <= 0.0:
            self.estimate = np.array(measured, dtype=float)
        else:
            predicted = self.estimate + moved
            innovation = measured - predicted
            innovation[2] = math.remainder(innovation[2], 2.0 * math.pi)
            self.estimate = predicted + (1.0 - a) * innovation
        if not first:  # the body-frame velocity over the period, for the latency estimate
            self.encoders = body_velocity(moved, true[2], self.dt)
        self.odometry = true
        return self.estimate.copy()

    def _slip(self, load: float, now: float) -> None:
        """A ``slip`` fault: the grasp breaks when its load [N], the mean over the control
        period, passes ``faults.slip_force``, once ``slip_settle`` has passed since it closed."""
        s = self.s
        limit = s.faults.slip_force
        if limit <= 0 or self.held_since is None or now - self.held_since < s.slip_settle:
            return
        if load <= limit:
            return
        self.held_since = None  # grasped again from the next period on: settles again
        if self.supervisor.mode.contact:
            self.slips.append(now)
            give_up = len(self.slips) > s.max_slips
            stop = give_up and not self._opened_as_planned()
            self.supervisor.slipped(now, give_up=give_up, stop=stop)
        else:  # let go already, the opening still on its way (a delay): it opens now
            self.world.set_grasp(False)
        # the hand came off the bar now: no grasp is wanted, the closings on their way are void
        self.grasp_wanted[:] = 0
        for _, _, grasp in self.pending:
            grasp[:] = np.minimum(grasp, self.world.data.eq_active[self.grasp_ids])

    def _opened_as_planned(self) -> bool:
        """The door is already as open as the plan lets go of it in this contact (to within
        ``max_door_lag``): a grasp given up there is not needed any more, the plan goes on."""
        planned = self.reference.at(self.supervisor.t_release).door
        sign = math.copysign(1.0, self.scene.door.swing)
        return sign * (self._measured_door() - planned) >= -self.s.max_door_lag

    def _measured_door(self) -> float:
        """The hinge encoder's angle [rad], corrected by where the hand's camera saw the
        handle (``Supervisor.door_offset``)."""
        return self.world.door_angle() + self.supervisor.door_offset

    def _supervise(self, t: float, pose: np.ndarray, door: float, planned: float) -> Command:
        """The supervisor's step. Under a ``delay`` fault the grasp it switches is a gripper
        command like the others: it switches the grasp as commanded so far
        (``grasp_wanted``), and the world's grasp follows ``faults.delay`` periods later
        (:meth:`_actuate`)."""
        if self.s.faults.delay <= 0:
            return self.supervisor.step(t, pose, door, planned)
        eq = self.world.data.eq_active
        actual = eq[self.grasp_ids].copy()
        eq[self.grasp_ids] = self.grasp_wanted
        try:
            return self.supervisor.step(t, pose, door, planned)
        finally:
            self.grasp_wanted = eq[self.grasp_ids].copy()
            eq[self.grasp_ids] = actual

    def _actuate(self) -> None:
        """Send this period's commands (``self.u`` and the arm's joint targets), or, with
        ``faults.delay``, those of that many periods ago; the base's scaled by the wheel slip."""
        world, f = self.world, self.s.faults
        u = self.u
        drive = np.array((u[0], 0.0, u[1]) if self.plan.drive == "unicycle" else u, dtype=float)
        self.pending.append(
            (drive * (1.0 - f.wheel_slip), self.q_arm.copy(), self.grasp_wanted.copy())
        )
        if self.estimator is not None:
            self.latency = self.estimator.update(self.encoders, drive)
        keep = self.latency if self.estimator is None else self.estimator.settings.max_periods
        if keep > 0:
            self.sent.append(drive.copy())
            del self.sent[:-keep]
        if len(self.pending) <= f.delay:  # the first commands are still on their way: the
            # base stands, the arm's servos hold the targets they had (at first the stowed arm)
            drive, q_arm = np.zeros(3), world.data.ctrl[world.arm_act].copy()
        else:
            drive, q_arm, grasp = self.pending.pop(0)
            if f.delay > 0:
                world.data.eq_active[self.grasp_ids] = grasp
        world.data.ctrl[world.drive_act] = drive
        world.data.ctrl[world.arm_act] = q_arm

    def _drive(self, pose: np.ndarray) -> None:
        """The base command: the tracker's at its rate, zero while the plan clock stands still."""
        clock = self.supervisor
        if clock.paused:
            self.u = (0.0,) * len(self.u)
        elif clock.plan_time + 1e-9 >= self.next_tracker:
            ahead = clock.plan_time + self.latency * self.dt  # when the command arrives
            self.u, info = self.tracker.step(ahead, tuple(float(v) for v in pose))
            self.tracker_times.append(float(info.step_time_s))
            self.tracker_failures += 0 if info.success else 1
            self.next_tracker = clock.plan_time + self.tracker_period

    def _arm(self, command: Command, pose: np.ndarray, door: float) -> tuple[np.ndarray, float]:
        """Aim the IK as the supervisor says, step it, send the joint targets to the servos."""
        world = self.world
        arm, held = self.arm, world.grasped or command.pushing
        if command.grip is not None and world.grasped:
            # a held handle: the target gives way along the panel and the vertical
            offset = self.compliance.update(
                world.grasp_wrench(), world.grip_position(), np.asarray(self.scene.door.hinge)
            )
            arm.set_ee_target(command.grip[0] + offset, command.grip[1])
        else:
            self.compliance.reset()
            if command.grip is not None:
                arm.set_ee_target(*command.grip)
            elif command.posture is not None:
                arm.set_posture(command.posture)
                arm.set_ee_target(None)
        step = arm.step(
            pose,
            command.panel,
            gripper_off_panel=command.gripper_off_panel,
            # where the panel will be when these joint targets arrive (a known latency)
            measured_door=door if held else door + self.latency * self.dt * world.door_rate(),
            # a free panel and the base move on their own: the arm gives way to them. Not while
            # the handle is held: the held panel moves with the hand and the base with it as
            # planned (the barriers see the panel at the IK's aim). With the base's motion
            # while held, 5 of the 46 pushes of bench --simulate --n 100 --seed 0 failed (the
            # base on the panel or the wall, the upper arm on the handle)
            door_rate=0.0 if held else world.door_rate(),
            base_velocity=np.zeros(3) if held else world.base_velocity(),
            held=held,
        )
        ik_grip = arm.grip_pose()[0]
        target = arm.target_position if arm.reaching else None
        ik_error = float("nan") if target is None else float(np.linalg.norm(ik_grip - target))
        self.ik_times.append(step.solve_time_s)
        self.ik_failures += 0 if step.ok else 1
        self.q_arm = np.asarray(step.q_arm, dtype=float)
        return ik_grip, ik_error

    def _record(self, ref: ReferencePoint, ik_grip: np.ndarray, ik_error: float) -> None:
        world, u = self.world, self.u
        face = self.supervisor.mode.face
        gap = float(np.linalg.norm(world.grip_position() - world.handle_position(face)))
        if world.grasped:
            self.max_ee_error = max(self.max_ee_error, gap)
        true_pose = world.base_pose()
        values = (
            float(world.data.time),
            true_pose[0],
            true_pose[1],
            true_pose[2],
            ref.x,
            ref.y,
            ref.theta,
            world.door_angle(),
            ref.door,
            gap if world.grasped else float("nan"),
            gap,
            float(np.linalg.norm(world.grip_position() - ik_grip)),
            ik_error,
            float(world.grasped),
            u[0],
            u[1],
            u[2] if len(u) > 2 else 0.0,
        )
        for k, v in zip(SERIES, values, strict=True):
            self.log[k].append(float(v))

    def result(self, wall: float, video: Path | None) -> SimResult:
        s, sup = self.s, self.supervisor
        sim_time = float(self.world.data.time)
        series = {k: np.asarray(v) for k, v in self.log.items()}
        metrics = _metrics(
            self.scene, self.plan, s, self.world, series, self.contacts, self.max_ee_error
        )
        first = sup.entered(Phase.HOLD), sup.entered(Phase.PUSH)  # the first contact made
        grasp_at = min((x for x in first if x is not None), default=None)
        release_at = sup.entered(Phase.RELEASE)
        planned_pushes = [i for i, g in enumerate(sup.grasps) if g[3] == "push"]
        missed = sorted(set(planned_pushes) - self.contacts.pushes_touched)
        w = self.window  # one grasp, or the schedule's grasps: from the first to the last
        t_grasp, t_release = (w[0][0], w[-1][1]) if isinstance(w, list) else w
        metrics.update(
            {
                "solver_failures": self.ik_failures + self.tracker_failures,
                "ik_failures": self.ik_failures,
                "tracker_failures": self.tracker_failures,
                "tracker": self.tracker.name,
                "tracker_solver": s.tracker_solver if self.tracker.name == "mpc" else None,
                "sim_time_s": round(sim_time, 4),
                "wall_time_s": round(wall, 4),
                "real_time_factor": round(sim_time / wall, 2) if wall > 0 else None,
                "video": video is not None,
                "control_rate_hz": 1.0 / self.dt,
                "ik_time_ms_mean": round(1e3 * float(np.mean(self.ik_times)), 4),
                "ik_time_ms_p95": round(1e3 * float(np.percentile(self.ik_times, 95)), 4),
                "tracker_time_ms_mean": round(1e3 * float(np.mean(self.tracker_times)), 4),
                "tracker_time_ms_max": round(1e3 * float(np.max(self.tracker_times)), 4),
                "grasp_time_s": None if grasp_at is None else round(grasp_at, 3),
                "release_time_s": None if release_at is None else round(release_at, 3),
                "planned_door_window_s": [round(t_grasp, 3), round(t_release, 3)],
                "grasps": sup.closings,
                "push_windows_s": _windows(sup.history, Phase.PUSH, sim_time),
                # planned pushes in which the fingertips never touched the panel: a run that
                # opened the door without its planned push did not execute the plan
                "pushes_missed": missed,
                "regrasps": sup.regrasps,
                "faults": s.faults.label,
                "fault_seed": s.faults.seed,  # with the label, repeats the run (--fault-seed)
                "latency_periods": self.latency,  # the command latency compensated at the end
                "latency_estimated": self.estimator is not None,
                # (plan-clock-free) simulated time [s] and the estimate each time it moved
                "latency_changes": (
                    []
                    if self.estimator is None
                    else [[round(k * self.dt, 2), n] for k, n in self.estimator.changes[:20]]
                ),
                "slips": len(self.slips),
                "gave_up_s": None if sup.stopped_at is None else round(sup.stopped_at, 3),
                "grasp_force_n_p95": _p95(self.grasp_forces),
                "grasp_force_n_max": round(max(self.grasp_forces, default=0.0), 2),
                "slip_times_s": [round(t, 3) for t in self.slips[:20]],
                "regrasp_events": sup.regrasp_events,
                "paused_s": round(max(sim_time - sup.plan_time, 0.0), 3),  # never "-0.0"
                **self._replan_metrics(),
            }
        )
        metrics["success"] = bool(
            metrics["door_opened"]
            and metrics["goal_error_m"] <= s.goal_tolerance
            and metrics["collisions"] == 0
            and grasp_at is not None
            and not missed
        )
        return SimResult(metrics, series, None if video is None else Path(video))


def predict_base(
    pose: Sequence[float], commands: Sequence[Sequence[float]], dt: float
) -> np.ndarray:
    """The base pose (x [m], y [m], theta [rad]) after each of ``commands`` (body-frame forward,
    lateral [m/s] and yaw [rad/s] velocities) has acted for ``dt`` [s], in order, each on its
    exact arc (:func:`doorway.kinematics.arc_displacement`): the model of a Smith predictor."""
    p = np.array(pose, dtype=float)
    for vx, vy, w in commands:
        dx, dy = arc_displacement(p[2], w, vx, vy, dt)
        p += (float(dx), float(dy), w * dt)
    return p


def _replan_metrics_of(log: list, mode: str) -> dict[str, Any]:
    """The re-solves of one run (replanning ``mode``: "on", "off" or "off (why)"): how many,
    taken or not, their times [ms]."""
    times = [1e3 * r.solve_time_s for r in log]
    rejected = [r for r in log if not r.accepted]
    return {
        "replan": mode,
        "replans": len(log),
        "replans_rejected": len(rejected),
        "replan_solve_ms_p50": round(float(np.median(times)), 2) if times else None,
        "replan_solve_ms_p95": round(float(np.percentile(times, 95)), 2) if times else None,
        "replan_verify_ms_p50": (
            round(float(np.median([1e3 * r.verify_time_s for r in log])), 2) if log else None
        ),
        "replan_rejections": [[round(r.t, 2), r.reason[:160]] for r in rejected[:10]],
    }


def _p95(values: list[float]) -> float:
    return round(float(np.percentile(values, 95)), 2) if values else 0.0


def _windows(history: list, phase: Phase, end: float) -> list[list[float]]:
    """[[entered, left], ...] [s] of simulated time for each stay in ``phase``."""
    out = []
    for (t, p), nxt in zip(history, [*history[1:], (end, None)], strict=True):
        if p is phase:
            out.append([round(t, 3), round(nxt[0], 3)])
    return out


def _grasp_window(
    plan: Plan, motion: tuple[float, float]
) -> tuple[float, float] | list[tuple[float, float, int, str, float]]:
    """(grasp, release) times [s] of the plan's one start-side grasp (its door motion when the
    plan has no contact schedule), or its schedule of contacts ``[(start, end, face, mode,
    distance)]`` (face +1 the start-side face, -1 the goal-side one; mode "grasp" of that
    face's handle or "push" of the face, ``distance`` [m] from the hinge)."""
    contacts = plan.contacts
    if not contacts:
        return motion
    if len(contacts) == 1 and contacts[0].face == "start_side" and contacts[0].mode == "grasp":
        return contacts[0].t_start, contacts[0].t_end
    return [(c.t_start, c.t_end, c.face_sign, c.mode, c.distance) for c in contacts]


class _Video:
    """Offscreen frames of the run at ``video_fps``, written as an MP4."""

    def __init__(self, world: World, s: SimSettings, path: Path) -> None:
        import imageio.v2 as imageio

        self.renderer, self.camera = _make_renderer(world, s)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.writer = imageio.get_writer(
            path, fps=s.video_fps, codec="libx264", quality=7, macro_block_size=8
        )
        self.fps = s.video_fps
        self.next_frame = 0.0

    def capture(self, data) -> None:
        if data.time + 1e-9 >= self.next_frame:
            self.renderer.update_scene(data, self.camera)
            self.writer.append_data(self.renderer.render())
            self.next_frame += 1.0 / self.fps

    def close(self) -> None:
        self.renderer.close()
        self.writer.close()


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
    sign = math.copysign(1.0, door.swing)
    opening = (series["door"][-1] - door.closed_angle) * sign
    # a door closer shuts the released door behind the robot: opened is the widest opening
    widest = float(np.max((series["door"] - door.closed_angle) * sign))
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
        "final_door_angle_deg": round(math.degrees(opening), 3) + 0.0,  # no "-0"
        "door_swing_deg": round(math.degrees(abs(door.swing)), 3),
        "max_door_angle_deg": round(math.degrees(widest), 3) + 0.0,
        "door_opened": bool(widest >= s.open_fraction * abs(door.swing)),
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
    for k, (t0, t1) in enumerate(result.metrics.get("push_windows_s", [])):
        ax.axvspan(t0, t1, color="tab:orange", alpha=0.15, label=None if k else "pushed")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("door opening [deg]")
    ax.legend(fontsize=8)
    ax.set_title("door")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
