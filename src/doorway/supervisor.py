"""The execution supervisor: the arm's phase, the grasp, and the plan clock.

Each control step :meth:`Supervisor.step` takes the measured base pose and door angle and the
plan's door angle and decides three things:

- the arm's :class:`Command`: a grip target (or a posture), the panel angle the IK's barriers
  see, and whether the gripper is kept off the panel;
- the contact: which handle bar the grasp equality holds, if any. :meth:`Supervisor._enter` is
  the only place where a contact is made or broken;
- the plan clock: it runs with simulated time except during the bar change, while the door
  is more than ``max_door_lag`` behind the plan, and while a grasp is late (the hand not yet on
  the bar at the planned grasp; at most ``grasp_wait``); meanwhile the base stands still.

The phases, in order (docs/simulation.md, "Arm phases"): READY (stowed) until
``pregrasp_time`` before the plan moves the door; APPROACH to a pre-grasp pose ``standoff`` back
from the handle; GRASP onto it, closing the grasp within ``grasp_distance``; HOLD, pushing or
pulling the door along the plan; RELEASE once the plan's grasp ends (grasp open, gripper backs
off); EXIT (arm stowed). A planned schedule of contacts (a contact switch) goes from EXIT back
to APPROACH for its next contact, on the plan clock; a planned push goes through GRASP onto
the face and then PUSH instead of HOLD: the fingertips pressed on the face at the planned
point, no equality, the door moved by the contact alone. Without a schedule, on pull doors
BRAKE (the door held still) and REGRASP (round the free edge onto the other face's bar), both
on a paused plan clock, then HOLD again, change bars when the base is about to pass behind the
held face.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from .manipulator import STOWED

if TYPE_CHECKING:
    from collections.abc import Callable

    from .simulation import SimSettings
    from .world import World

Pose = tuple[np.ndarray, np.ndarray]  # position (3,), rotation (3, 3) in the world


class Phase(Enum):
    READY = "ready"  # arm in its ready posture
    APPROACH = "approach"  # to the pre-grasp pose, standoff back from the handle
    GRASP = "grasp"  # onto the handle; the grasp closes within grasp_distance
    HOLD = "hold"  # the arm moves the door along the plan through the grasp
    PUSH = "push"  # the fingertips press the face at the planned point (no grasp equality)
    BRAKE = "brake"  # bar change, first: the door held still until it stops (clock paused)
    REGRASP = "regrasp"  # bar change: round the free edge onto the other bar (clock paused)
    RELEASE = "release"  # grasp open, the gripper backs off the handle
    EXIT = "exit"  # arm stowed while the base drives on


_HELD = frozenset({Phase.HOLD, Phase.BRAKE, Phase.REGRASP, Phase.PUSH})  # the release ends them
_PAUSED = frozenset({Phase.BRAKE, Phase.REGRASP})  # the plan clock stands still


@dataclass(frozen=True, eq=False)
class BarChange:
    """The gripper's way from one handle bar to the other, around the panel's free edge.

    Legs (each ``leg`` seconds): back off the held bar along its approach; out past the free
    edge on the held face's side; across to the other face's side, turning the gripper; to the
    pre-grasp pose of the other bar; onto the other bar. The first four points are laid out at
    the release (:meth:`laid_out`); the last two follow the other bar as the door moves.
    """

    front_approach: float  # [rad] approach on the held bar (start-side face)
    back: float  # [rad] approach on the other bar
    leg: float  # [s] per leg
    standoff: float  # [m] pre-grasp distance back from a bar
    points: tuple[np.ndarray, ...] = ()  # the fixed way points, set by laid_out()
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))  # on the held bar

    LEGS: ClassVar[int] = 5  # the way's legs (six points)

    def laid_out(self, world: World, door: float, clearance: float) -> BarChange:
        """The way from the held bar at panel angle ``door``, ``clearance`` past the edge."""
        p0, R0 = world.handle_pose(door, self.front_approach, 1)
        along = np.array([math.cos(door), math.sin(door), 0.0])
        out = _face_normal(world, door)
        edge = np.array([*world.scene.door.free_edge(door), p0[2]]) + along * clearance
        # off the held bar straight away from the face first (the fixed fingers stand for an
        # opened gripper: they pass through the bar, the gripper never collides with it)
        points = (p0, p0 + out * self.standoff, edge + out * clearance, edge - out * clearance)
        return replace(self, points=points, rotation=R0)

    def target(self, elapsed: float, world: World, door: float) -> Pose:
        """Target ``elapsed`` seconds after the release; the other bar is taken at ``door``."""
        import pinocchio as pin

        p4, R4 = world.handle_pose(door, self.back, -1)
        points = [*self.points, p4 - R4[:, 2] * self.standoff, p4]
        R0 = self.rotation
        rotations = [R0, R0, R0, R4, R4, R4]
        u = elapsed / self.leg
        k = min(int(u), len(points) - 2)
        f = float(np.clip(u - k, 0.0, 1.0))
        p = (1 - f) * points[k] + f * points[k + 1]
        Ra, Rb = rotations[k], rotations[k + 1]
        R = Ra @ pin.exp3(f * pin.log3(Ra.T @ Rb))
        return p, R

    def around_edge(self, elapsed: float) -> bool:
        """On the legs around the free edge (the gripper is then kept off the panel)."""
        return 1.0 <= elapsed / self.leg < self.LEGS - 1

    def at_last_leg(self, elapsed: float) -> bool:
        return elapsed / self.leg >= self.LEGS - 1


def _face_normal(world: World, door: float) -> np.ndarray:
    """Outward normal of the start-side face (bar +1) at panel angle ``door``."""
    side = float(world.scene.start_side)
    return side * np.array([-math.sin(door), math.cos(door), 0.0])


@dataclass(frozen=True, eq=False)
class Mode:
    """The supervisor's state: the phase, since when, and the contact it holds."""

    phase: Phase
    since: float = 0.0  # [s] simulated time the phase began
    face: int = 1  # bar held or aimed at: +1 on the start-side face, -1 on the other face
    contact: bool = False  # the grasp equality holds bar ``face``
    way: BarChange | None = None  # BRAKE, REGRASP: the bar change under way


@dataclass(frozen=True, eq=False)
class Command:
    """What the arm does this control step."""

    panel: float  # [rad] the panel angle the IK's barriers see
    grip: Pose | None = None  # grip point target; None: no grip task
    posture: np.ndarray | None = None  # without a grip target: stow into it (None: as it is)
    gripper_off_panel: bool = False  # keep the hand (wrist 3, palm, fingertips) off the panel too
    pushing: bool = False  # the hand presses the panel: the arm moves it, as a held one


class Supervisor:
    """Phases, contact and plan clock of one execution (see the module's docstring).

    ``window`` is the plan's grasp ``(t_grasp, t_release)`` in plan time, or its schedule of
    contacts ``[(t_grasp, t_release, face[, mode, distance]), ...]`` (face +1 the start-side
    face, -1 the other; mode "grasp" of that face's bar, the default, or "push" of the face
    ``distance`` [m] from the hinge): after each release the arm stows, and ``pregrasp_time``
    before the next contact it reaches for it; ``dt`` the control period; ``on_release()``
    runs whenever a grasp opens (the simulator restarts the IK's integration from the measured
    joints there); ``stowed`` [rad] is the arm's posture in EXIT (default ``STOWED``; the
    simulator turns it over the base, :func:`doorway.robots.stowed_posture`).
    """

    def __init__(
        self,
        world: World,
        window: tuple[float, float] | list[tuple],
        dt: float,
        settings: SimSettings,
        on_release: Callable[[], None] = lambda: None,
        stowed: np.ndarray | None = None,
    ) -> None:
        self.world = world
        self.stowed = _STOWED if stowed is None else np.array(stowed, dtype=float)
        self.stowed.setflags(write=False)
        grasps = window if isinstance(window, list) else [window]
        self.grasps = [_contact(g, world) for g in grasps]
        # the current contact: t_grasp in simulated time, t_release in plan time
        self.t_grasp, self.t_release, self.face, self.kind, self.distance = self.grasps[0]
        self.next_grasp = 1  # index of the contact after the current one
        self.release_door = 0.0  # [rad] the panel's angle when the last push ended
        self.dt = dt
        self.s = settings
        self.on_release = on_release
        self.mode = Mode(Phase.READY)
        self.history: list[tuple[float, Phase]] = [(0.0, Phase.READY)]
        self.plan_time = 0.0  # [s] the plan clock
        self.paused = False  # the plan clock stood still at the last step: stop the base
        self.waiting_for_door = False  # ... only because the held door lags the plan
        self.approach = 0.0  # [rad] turn of the grasp about the bar (see World.handle_pose)
        self.closings = 0  # times a grasp closed (a bar change's or a schedule's next too)
        self.regrasps = 0  # bar changes started
        self.regrasp_events: list[dict[str, float]] = []  # requested, released, grasped/gave up
        self.slipped_at: float | None = None  # [s] the grasp slipped; GRASP closes it again
        self.stopped_at: float | None = None  # [s] gave up (slipped too often): the base stands
        self.rng = np.random.default_rng([settings.faults.seed, 2])  # the handle's sensing noise
        # [rad] added to the hinge encoder's angle: the panel where the sensed bar puts it
        self.door_offset = 0.0
        self.brake_since: float | None = None  # [s] the plan let go of the held door (_let_go)
        self._act = {
            Phase.READY: self._ready,
            Phase.APPROACH: self._approach,
            Phase.GRASP: self._grasp,
            Phase.HOLD: self._hold,
            Phase.PUSH: self._push,
            Phase.BRAKE: self._brake,
            Phase.REGRASP: self._regrasp,
            Phase.RELEASE: self._release,
            Phase.EXIT: self._exit,
        }

    # ---- the step ------------------------------------------------------------------------------

    def step(self, t: float, pose: np.ndarray, door: float, planned_door: float) -> Command:
        """Decide at simulated time ``t`` from the measured ``pose`` and ``door`` angle and the
        plan's door angle at the plan clock; then advance the plan clock unless it waits."""
        if self.mode.phase in _HELD and self.plan_time >= self.t_release and self._let_go(t):
            self.release_door = door
            self._enter(Mode(Phase.RELEASE, t, self.mode.face), t)
        command = self._act[self.mode.phase](t, pose, door, planned_door)
        # a held door that lags stops the plan clock (the arm catches up with the plan); a pushed
        # one does not: the base drives on with the plan and the hand on with it (stopped, an
        # arm at the end of its reach pushed no further: a feed-forward run waited for ever)
        lagging = self.mode.contact and abs(planned_door - door) > self.s.max_door_lag
        other = (
            self.mode.phase in _PAUSED
            or self.slipped_at is not None
            or self.stopped_at is not None
            or self.grasp_late(t)
        )
        self.paused = lagging or other
        self.waiting_for_door = lagging and not other  # only the door's lag stops the clock
        if not self.paused:
            self.plan_time += self.dt
        return command

    def _let_go(self, t: float) -> bool:
        """Whether a contact the plan ends now may end: a held handle once the door has
        (nearly) stopped (``release_door_rate``), at most ``release_brake_max`` after the plan
        let go, and not so late that the backoff would run into the reach for the schedule's
        next contact; until then the hold goes on (the plan's door stands still after its
        contact), so that the door does not coast into the opening hand. A push ends at once."""
        s = self.s
        if self.mode.phase is not Phase.HOLD or not self.mode.contact:
            return True
        reach = self._next_reach()
        if reach is not None and self.plan_time + s.backoff_time + self.dt >= reach:
            return True
        if self.brake_since is None:
            self.brake_since = t
        still = abs(self.world.door_rate()) < s.release_door_rate
        return still or t - self.brake_since >= s.release_brake_max

    def slipped(self, t: float, give_up: bool = False, stop: bool = True) -> None:
        """The grasp broke at ``t`` (a ``slip`` fault): grasp the same bar again on a paused
        plan clock (GRASP), or, with ``give_up`` (too many slips), let go and stow; with
        ``stop`` too the base stops where it is (a clean failure), without it the plan goes on
        (the door is already where the plan lets go of it)."""
        mode = self.mode
        if give_up:
            self.slipped_at = None
            if stop:
                self.stopped_at = t
            self.release_door = self.world.door_angle()
            self.t_release = self.plan_time  # no contact of this grasp any more
            self._enter(Mode(Phase.RELEASE, t, mode.face), t)
            return
        if not mode.contact:
            return
        self.slipped_at = t
        self._enter(Mode(Phase.GRASP, t, mode.face), t)

    def grasp_late(self, t: float) -> bool:
        """The hand is not on the bar at the planned grasp (simulated time ``t`` past the
        closing step, at most ``SimSettings.grasp_wait``): the plan clock waits for it, as it
        does for the re-grasp after a slip. After the wait the plan goes on, and the grasp
        closes whenever the hand gets there."""
        return (
            self.mode.phase is Phase.GRASP
            and self.kind == "grasp"
            and self.slipped_at is None
            and self.t_grasp <= t <= self.t_grasp + self.s.grasp_wait
        )

    def entered(self, phase: Phase) -> float | None:
        """Simulated time the run first entered ``phase``; None if it never did."""
        return next((t for t, p in self.history if p is phase), None)

    def _enter(self, mode: Mode, t: float) -> None:
        """Switch to ``mode``: the one place where the grasp equality is switched."""
        old = self.mode
        kept = old.contact and mode.contact and mode.face == old.face
        releasing = mode.phase is Phase.RELEASE and old.phase is not Phase.RELEASE
        if (old.contact and not kept) or releasing:
            # let go (the release opens the gripper even after a bar change that gave up)
            self.world.set_grasp(False)
            self.on_release()
        if mode.contact and not kept:
            self.world.set_grasp(True, mode.face)
            self.closings += 1
        if mode.phase is not old.phase:
            self.history.append((t, mode.phase))
            self.brake_since = None  # a hold that goes on past the plan's release starts anew
        self.mode = mode

    def _gap(self, face: int) -> float:
        """[m] grip point to the grasp site of bar ``face``."""
        w = self.world
        return float(np.linalg.norm(w.grip_position() - w.handle_position(face)))

    # ---- one method per phase: this step's command and the transitions out ---------------------

    def _ready(self, t: float, pose: np.ndarray, door: float, planned: float) -> Command:
        if t >= self.t_grasp - self.s.pregrasp_time:
            self._enter(Mode(Phase.APPROACH, t, self.face), t)
            return self._approach(t, pose, door, planned)
        return Command(panel=door)  # the arm keeps the posture it started in

    @property
    def pushing(self) -> bool:
        """The hand presses the panel in a planned push."""
        return self.mode.phase is Phase.PUSH

    @property
    def push_index(self) -> int | None:
        """Index in the schedule of the push under way (None: no push)."""
        return self.next_grasp - 1 if self.pushing else None

    @property
    def on_the_face(self) -> bool:
        """The gripper may touch the panel: in a planned push, and in the release after it
        (``backoff_time``) while the fingertips leave the face they pushed. Measured: the
        coasting panel followed a backing fingertip for 6 ms on the right-hinged corridor;
        on seed 0 scene-0034 of benchmarks/pushes.py the panel touched the backing fingers
        0.12 s after the push for 0.33 s, 0.8 mm deep, with the door at its stop."""
        leaving = self.mode.phase is Phase.RELEASE and self.kind == "push"
        return self.pushing or leaving

    def _target(self, door: float, face: int, approach: float = 0.0) -> Pose:
        """The grasp of face ``face``'s bar (turned ``approach`` about it), or, in a planned
        push, the point of that face it presses."""
        if self.kind == "push":
            return self.world.push_pose(door, face, self.distance)
        return self.world.handle_pose(door, approach, face)

    def _pregrasp(self, t: float, door: float) -> Pose:
        """The standoff pose, closing in on the handle (or the pushed point) over the last half
        of the reach."""
        s = self.s
        p, R = self._target(door, self.face)
        back = float(np.clip((self.t_grasp - t) / (0.5 * s.pregrasp_time), 0.0, 1.0))
        return p - R[:, 2] * s.standoff * back, R

    def _approach(self, t: float, pose: np.ndarray, door: float, planned: float) -> Command:
        # onto the handle for the second half of the reach, and in time to close the grasp
        onto = min(self.t_grasp - 0.5 * self.s.pregrasp_time, self.t_grasp - self.dt)
        if t >= onto:
            if self.kind == "grasp" and self.s.sense_handle:
                # close up, the hand's camera sees the bar: aim at it from here on
                s = self.s
                raw = door - self.door_offset
                self.door_offset = self.world.sense_handle(
                    self.face, raw, s.handle_sensing_noise, self.rng
                )
                door = raw + self.door_offset
            self._enter(Mode(Phase.GRASP, t, self.face), t)
            return self._grasp(t, pose, door, planned)
        # the hand is kept off the panel until it holds the handle (its fingers swept the panel
        # of a door whose handle is near the free edge)
        return Command(panel=door, grip=self._pregrasp(t, door), gripper_off_panel=True)

    def _grasp(self, t: float, pose: np.ndarray, door: float, planned: float) -> Command:
        grip = self._pregrasp(t, door)
        if self.kind == "push":  # on the face at the planned time: press it from now on
            if t >= self.t_grasp - self.dt:
                self._enter(Mode(Phase.PUSH, t, self.face), t)
                return self._push(t, pose, door, planned)
            return Command(panel=door, grip=grip, gripper_off_panel=True)
        if t >= self.t_grasp - self.dt and self._gap(self.face) < self.s.grasp_distance:
            self.slipped_at = None
            self._enter(Mode(Phase.HOLD, t, self.face, contact=True), t)
            return Command(panel=door, grip=grip)
        if self.slipped_at is not None and t - self.slipped_at > self.s.regrasp_timeout:
            self.slipped(t, give_up=True)  # the hand never got back onto the bar
        return Command(panel=door, grip=grip, gripper_off_panel=True)

    def _hold(self, t: float, pose: np.ndarray, door: float, planned: float) -> Command:
        s, w, mode = self.s, self.world, self.mode
        face = mode.face
        lead = float(np.clip(planned - door, -s.max_door_lead, s.max_door_lead))
        aim = door + lead  # the IK (and its barriers) see the panel where it is going
        wanted = w.approach_angle(aim, pose, s.max_approach, face)
        step_max = s.approach_rate * self.dt
        self.approach += float(np.clip(wanted - self.approach, -step_max, step_max))
        grip = w.handle_pose(aim, self.approach, face)
        if not mode.contact and self._gap(face) < s.grasp_distance:
            # a bar change that gave up: close as soon as the gripper is there
            self._enter(replace(mode, contact=True), t)
        if (
            s.regrasp
            and len(self.grasps) == 1  # a planned schedule changes bars on the plan clock
            and w.scene.door.has_handle("goal_side")  # [door] handles: no bar to change to
            and face == 1
            and self.mode.contact
            and w.face_distance(door, pose) < s.regrasp_face_distance
        ):
            # the base is about to pass behind the held face: stop the door, then change bars
            back = (
                w.approach_angle(door, pose, s.max_approach, -1)
                if s.regrasp_approach is None
                else s.regrasp_approach
            )
            way = BarChange(self.approach, back, s.regrasp_leg_time, s.standoff)
            self._enter(replace(self.mode, phase=Phase.BRAKE, since=t, way=way), t)
            self.regrasps += 1
        return Command(panel=aim, grip=grip)

    def _push(self, t: float, pose: np.ndarray, door: float, planned: float) -> Command:
        # as a held door: the IK aims at the face where the plan takes it (at most
        # max_door_lead ahead of the measured panel), pressed push_depth into it; the panel
        # moves on the fingertips' contact, and lags or coasts where the plan's would not
        s = self.s
        aim = door + float(np.clip(planned - door, -s.max_door_lead, s.max_door_lead))
        grip = self.world.push_pose(aim, self.face, self.distance, s.push_depth)
        return Command(panel=aim, grip=grip, pushing=True)

    def _brake(self, t: float, pose: np.ndarray, door: float, planned: float) -> Command:
        # follow the door without lead (it slows down on the hinge friction) so that it does not
        # coast into the gripper after the release
        s, mode = self.s, self.mode
        way = _way(mode)
        grip = self.world.handle_pose(door, way.front_approach, 1)
        still = abs(self.world.door_rate()) < s.regrasp_door_rate
        waited = t - mode.since
        if waited >= s.regrasp_brake_time and (still or waited >= s.regrasp_brake_max):
            way = way.laid_out(self.world, door, s.regrasp_clearance)
            # aim at (and measure against) the other bar from now on
            self._enter(Mode(Phase.REGRASP, t, -1, contact=False, way=way), t)
            self.regrasp_events.append(
                {"requested_s": round(mode.since, 3), "released_s": round(t, 3)}
            )
        return Command(panel=door, grip=grip)

    def _regrasp(self, t: float, pose: np.ndarray, door: float, planned: float) -> Command:
        mode = self.mode
        way, elapsed = _way(mode), t - mode.since
        command = Command(
            panel=door,
            grip=way.target(elapsed, self.world, door),
            gripper_off_panel=way.around_edge(elapsed),
        )
        if way.at_last_leg(elapsed):
            if self._gap(mode.face) < self.s.grasp_distance:
                self._enter(Mode(Phase.HOLD, t, mode.face, contact=True), t)
                self.regrasp_events[-1]["grasped_s"] = round(t, 3)
            elif elapsed > self.s.regrasp_timeout:
                self._enter(Mode(Phase.HOLD, t, mode.face), t)  # give up; the run will show it
                self.regrasp_events[-1]["gave_up_s"] = round(t, 3)
        return command

    def _release(self, t: float, pose: np.ndarray, door: float, planned: float) -> Command:
        s, mode = self.s, self.mode
        if t - mode.since >= s.backoff_time:
            self._enter(Mode(Phase.EXIT, t, mode.face), t)
            return self._exit(t, pose, door, planned)
        # off a pushed face where the push left it (the panel coasts on), off a bar as it is
        at = self.release_door if self.kind == "push" else door
        p, R = self._target(at, mode.face, self.approach)
        backed = min(1.0, (t - mode.since) / s.backoff_time)
        return Command(
            panel=door, grip=(p - R[:, 2] * s.standoff * backed, R), gripper_off_panel=True
        )

    def _exit(self, t: float, pose: np.ndarray, door: float, planned: float) -> Command:
        reach = self._next_reach()  # the schedule's next contact, on the plan clock
        if reach is not None and self.plan_time >= reach:
            start, end, face, kind, distance = self.grasps[self.next_grasp]
            self.next_grasp += 1
            self.t_grasp = start + (t - self.plan_time)  # in simulated time
            self.t_release, self.face, self.approach = end, face, 0.0
            self.kind, self.distance = kind, distance
            self._enter(Mode(Phase.APPROACH, t, face), t)
            return self._approach(t, pose, door, planned)
        return Command(panel=door, posture=self.stowed, gripper_off_panel=True)

    def _next_reach(self) -> float | None:
        """[s] plan time the arm reaches for the schedule's next contact (``pregrasp_time``
        before it); None after the last one."""
        if self.next_grasp >= len(self.grasps):
            return None
        return self.grasps[self.next_grasp][0] - self.s.pregrasp_time


_STOWED = np.array(STOWED)
_STOWED.setflags(write=False)


def _contact(g: tuple, world: World) -> tuple[float, float, int, str, float]:
    """(start [s], end [s], face, mode, distance [m]) of one contact of the schedule; a grasp
    without a mode or distance is of the handle."""
    face = int(g[2]) if len(g) > 2 else 1
    kind = str(g[3]) if len(g) > 3 else "grasp"
    if kind not in ("grasp", "push"):
        raise ValueError(
            f"contact {g!r} of the schedule: mode {kind!r} is neither 'grasp' nor 'push'"
        )
    distance = float(g[4]) if len(g) > 4 else world.scene.door.handle_distance
    return float(g[0]), float(g[1]), face, kind, distance


def _way(mode: Mode) -> BarChange:
    if mode.way is None:  # (BRAKE and REGRASP are always entered with one)
        raise RuntimeError(f"phase {mode.phase.value} has no bar change")
    return mode.way
