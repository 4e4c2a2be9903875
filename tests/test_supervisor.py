"""The execution supervisor on a stand-in world: phases, the grasp switch and the plan clock."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from doorway.scene import Door
from doorway.simulation import SimSettings
from doorway.supervisor import Phase, Supervisor

DT = 0.04  # [s] control period
WINDOW = (4.0, 10.0)  # [s] the plan moves the door between these plan times


class StandInWorld:
    """What the supervisor reads from and switches in a World, without physics.

    ``gap`` is the grip point's distance to either bar, ``face_distance`` the base's to the held
    face's plane; the tests set them."""

    def __init__(self, handles: str = "both") -> None:
        door = Door((0.0, 0.0), 0.0, -0.5 * math.pi, 0.9, 0.8, handles=handles)  # a real record
        self.scene = SimpleNamespace(start_side=1, door=door)
        self.gap = 0.0
        self.face = 1.0  # [m] base centre to the held face's plane
        self.switches: list[tuple[bool, int]] = []

    def handle_pose(self, door, approach=0.0, face=1):
        return np.array([0.8 * math.cos(door), 0.8 * math.sin(door), 1.0]), np.eye(3)

    def push_pose(self, door, face, distance, depth=0.0):
        self.pushed_at = (door, face, distance, depth)
        return np.array([distance * math.cos(door), distance * math.sin(door), 1.0]), np.eye(3)

    def approach_angle(self, door, xy, limit, face=1):
        return 0.0

    def face_distance(self, door, xy):
        return self.face

    def sense_handle(self, face, door, sigma=0.0, rng=None):
        self.sensed = (face, door)
        return 0.0  # the door angle's correction [rad]: the bar is where the scene says

    def grip_position(self):
        return np.array([self.gap, 0.0, 0.0])

    def handle_position(self, face=1):
        return np.zeros(3)

    def door_rate(self):
        return 0.0

    def door_angle(self):
        return 0.0

    def set_grasp(self, active, face=1):
        self.switches.append((active, face))


class Driver:
    """A supervisor on a stand-in world, stepped at the control rate."""

    def __init__(self, handles: str = "both", window=WINDOW, **settings) -> None:
        self.world = StandInWorld(handles)
        self.released: list[float] = []
        self.sup = Supervisor(
            self.world, window, DT, SimSettings(**settings), on_release=self._released
        )
        self.i = 0
        self.t = 0.0

    def _released(self) -> None:
        self.released.append(self.t)

    def step(self, planned=0.0, door=0.0):
        self.t = self.i * DT
        self.i += 1
        return self.sup.step(self.t, np.zeros(3), door, planned)

    def run(self, until, planned=0.0, each=None, steps=2000):
        """Step until ``until(supervisor)``; returns the commands."""
        commands = []
        for _ in range(steps):
            if each is not None:
                each()
            commands.append(self.step(planned))
            if until(self.sup):
                return commands
        raise AssertionError(f"stuck in {self.sup.mode.phase} at step {self.i}")


def phases(sup):
    return [p for _, p in sup.history]


def test_push_goes_through_the_phases_and_switches_the_grasp_once():
    drive = Driver(regrasp=False)
    sup, world = drive.sup, drive.world
    commands = drive.run(lambda s: s.mode.phase is Phase.EXIT)
    assert phases(sup) == [Phase.READY, Phase.APPROACH, Phase.GRASP, Phase.HOLD, Phase.RELEASE,
                           Phase.EXIT]  # fmt: skip
    assert sup.entered(Phase.APPROACH) == pytest.approx(WINDOW[0] - 3.0)
    assert sup.entered(Phase.HOLD) == pytest.approx(WINDOW[0] - DT)  # closes in time
    assert sup.entered(Phase.RELEASE) == pytest.approx(WINDOW[1], abs=1.5 * DT)
    assert sup.entered(Phase.EXIT) == pytest.approx(sup.entered(Phase.RELEASE) + 1.0)
    assert world.switches == [(True, 1), (False, 1)]  # made once, broken once
    assert drive.released == [pytest.approx(sup.entered(Phase.RELEASE))]
    assert not sup.paused
    assert commands[0].grip is None and commands[0].posture is None  # ready: as it is
    assert commands[-1].grip is None and commands[-1].posture is not None  # exit: stowed
    # the hand is kept off the panel while it reaches for the handle, not while it holds it,
    # and again from the release on (a released arm that folds sweeps the panel shut)
    off = np.array([c.gripper_off_panel for c in commands])
    k = {p: round(sup.entered(p) / DT) for p in (Phase.APPROACH, Phase.HOLD, Phase.RELEASE)}
    assert off[k[Phase.APPROACH] : k[Phase.HOLD]].all()
    assert not off[k[Phase.HOLD] + 1 : k[Phase.RELEASE]].any()
    assert off[k[Phase.RELEASE] :].all()


def test_a_schedule_of_two_grasps_changes_bars_on_the_plan_clock():
    # a planned contact switch: the start-side bar, released and stowed, then the goal-side bar
    # reached for pregrasp_time before its grasp; the plan clock never stops
    schedule = [(4.0, 8.0, 1), (14.0, 17.0, -1)]
    drive = Driver(window=schedule)  # the bar change of the unplanned kind stays on, unused
    sup, world = drive.sup, drive.world
    world.face = -1.0  # the base behind the start-side face: no unplanned bar change either
    drive.run(lambda s: s.mode.phase is Phase.EXIT and s.next_grasp == 2)
    assert phases(sup) == [Phase.READY, Phase.APPROACH, Phase.GRASP, Phase.HOLD, Phase.RELEASE,
                           Phase.EXIT, Phase.APPROACH, Phase.GRASP, Phase.HOLD, Phase.RELEASE,
                           Phase.EXIT]  # fmt: skip
    holds = [t for t, p in sup.history if p is Phase.HOLD]
    releases = [t for t, p in sup.history if p is Phase.RELEASE]
    approaches = [t for t, p in sup.history if p is Phase.APPROACH]
    assert holds == [pytest.approx(4.0 - DT), pytest.approx(14.0 - DT, abs=1.5 * DT)]
    assert releases == [pytest.approx(8.0, abs=1.5 * DT), pytest.approx(17.0, abs=1.5 * DT)]
    assert approaches[1] == pytest.approx(14.0 - 3.0, abs=1.5 * DT)
    assert world.switches == [(True, 1), (False, 1), (True, -1), (False, 1)]
    assert sup.regrasps == 0 and not sup.paused
    assert sup.plan_time == pytest.approx(drive.t + DT)


def test_a_planned_push_presses_the_face_on_the_plan_clock_without_a_grasp():
    # a pull door without a goal-side handle: the start-side bar, then a push of the goal-side
    # face 0.6 m from the hinge; the push makes no grasp equality, keeps the hand on the panel,
    # aims at the plan's door (at most max_door_lead ahead) pressed push_depth into the face
    schedule = [(4.0, 8.0, 1, "grasp", 0.8), (14.0, 17.0, -1, "push", 0.6)]
    drive = Driver(window=schedule)
    sup, world = drive.sup, drive.world
    world.face = -1.0
    drive.run(lambda s: s.mode.phase is Phase.PUSH)
    assert sup.entered(Phase.PUSH) == pytest.approx(14.0 - DT, abs=1.5 * DT)
    assert sup.pushing and sup.on_the_face and not sup.paused
    command = drive.step(planned=0.4, door=0.3)  # the door behind the plan by 0.1 rad
    assert command.pushing and not command.gripper_off_panel and not sup.paused
    assert world.pushed_at == pytest.approx((0.4, -1, 0.6, SimSettings().push_depth))
    drive.run(lambda s: s.mode.phase is Phase.RELEASE, planned=0.4)
    released_at = sup.mode.since
    assert sup.on_the_face  # the panel may still touch the hand just after the push
    drive.step(planned=0.4, door=0.5)  # the released panel coasts on
    assert world.pushed_at[0] == pytest.approx(0.0)  # backs off where the push left the face
    drive.run(lambda s: drive.t - released_at > 0.5, planned=0.4)
    assert sup.on_the_face  # for the whole release
    commands = drive.run(lambda s: s.mode.phase is Phase.EXIT and s.next_grasp == 2)
    assert phases(sup)[-3:] == [Phase.PUSH, Phase.RELEASE, Phase.EXIT]
    assert phases(sup).count(Phase.HOLD) == 1 and not sup.pushing and not sup.on_the_face
    assert world.switches == [(True, 1), (False, 1), (False, 1)]  # no grasp for the push
    released = [t for t, p in sup.history if p is Phase.RELEASE][-1]
    assert released == pytest.approx(17.0, abs=1.5 * DT)
    assert not any(c.pushing for c in commands)
    # a pushed door that lags more than max_door_lag does not stop the plan clock (a held one
    # does): the base drives on and the hand with it; the aim is at most max_door_lead ahead
    lag = Driver(window=schedule)
    lag.world.face = -1.0
    lag.run(lambda s: s.mode.phase is Phase.PUSH)
    lag.step(planned=1.0, door=0.0)
    assert not lag.sup.paused
    assert lag.world.pushed_at[0] == pytest.approx(SimSettings().max_door_lead)


def test_the_next_grasp_of_a_schedule_waits_for_a_plan_clock_that_stood_still():
    # the first hold lags (the clock stands still 2 s): the second grasp's times are plan times,
    # so the arm reaches for it 2 s later in simulated time, and closes it then
    schedule = [(4.0, 8.0, 1), (14.0, 17.0, -1)]
    drive = Driver(window=schedule, regrasp=False)
    sup = drive.sup
    drive.run(lambda s: s.mode.phase is Phase.HOLD)
    for _ in range(round(2.0 / DT)):
        drive.step(planned=1.0)  # the door 1 rad behind the plan: the clock waits
    assert drive.t - sup.plan_time == pytest.approx(2.0, abs=1.5 * DT)
    drive.run(lambda s: s.mode.phase is Phase.EXIT and s.next_grasp == 2)
    holds = [t for t, p in sup.history if p is Phase.HOLD]
    approaches = [t for t, p in sup.history if p is Phase.APPROACH]
    assert approaches[1] == pytest.approx(14.0 - 3.0 + 2.0, abs=2.5 * DT)
    assert holds[1] == pytest.approx(14.0 - DT + 2.0, abs=2.5 * DT)


def test_a_door_behind_the_plan_stops_the_plan_clock_only_while_grasped():
    drive = Driver(regrasp=False)
    sup = drive.sup
    drive.run(lambda s: s.mode.phase is Phase.HOLD, planned=1.0)  # ran on until the grasp
    frozen = sup.plan_time
    assert sup.paused and frozen == pytest.approx(sup.entered(Phase.HOLD))
    drive.step(planned=1.0)
    assert sup.paused and sup.plan_time == frozen
    drive.step(planned=0.0)  # the door caught up
    assert not sup.paused and sup.plan_time == pytest.approx(frozen + DT)


def test_a_late_grasp_holds_the_plan_clock_until_the_hand_is_on_the_bar():
    # the hand is 5 cm short at the planned grasp (a delayed arm): the plan clock, and with it
    # the base, waits for it rather than driving the pull on without the door
    drive = Driver(regrasp=False)
    sup, world = drive.sup, drive.world
    world.gap = 0.05
    drive.run(lambda s: s.mode.phase is Phase.GRASP)
    drive.run(lambda s: s.paused)
    frozen = sup.plan_time
    assert frozen == pytest.approx(WINDOW[0] - DT, abs=1.5 * DT)  # at the planned closing
    for _ in range(round(0.5 / DT)):
        drive.step()
    assert sup.paused and sup.plan_time == frozen and sup.mode.phase is Phase.GRASP
    world.gap = 0.0  # the hand gets there: the grasp closes and the clock runs on at once
    drive.step()
    assert sup.mode.phase is Phase.HOLD and world.switches == [(True, 1)]
    assert not sup.paused and sup.plan_time == pytest.approx(frozen + DT)
    drive.run(lambda s: s.mode.phase is Phase.EXIT)  # the rest of the contact as planned
    assert sup.stopped_at is None


def test_a_grasp_still_open_after_the_wait_lets_the_plan_go_on():
    drive = Driver(regrasp=False, grasp_wait=1.0)
    sup, world = drive.sup, drive.world
    world.gap = 0.05  # not on the bar
    drive.run(lambda s: s.paused)
    frozen = sup.plan_time
    drive.run(lambda s: not s.paused)
    assert drive.t == pytest.approx(WINDOW[0] + 1.0, abs=1.5 * DT)  # waited grasp_wait
    assert sup.plan_time == pytest.approx(frozen + DT) and sup.mode.phase is Phase.GRASP
    drive.run(lambda s: s.plan_time > frozen + 1.0)  # the plan goes on without the grasp
    world.gap = 0.0
    drive.step()  # the hand gets there late: the grasp closes all the same
    assert sup.mode.phase is Phase.HOLD and world.switches == [(True, 1)]
    assert sup.stopped_at is None


def test_the_bar_change_holds_the_plan_clock_and_grasps_the_other_bar():
    drive = Driver()
    sup, world = drive.sup, drive.world
    world.face = 0.0  # the base is at the held face's plane as soon as it holds the door
    commands = drive.run(lambda s: bool(s.regrasp_events) and "grasped_s" in s.regrasp_events[-1])
    assert phases(sup)[3:] == [Phase.HOLD, Phase.BRAKE, Phase.REGRASP, Phase.HOLD]
    assert world.switches == [(True, 1), (False, 1), (True, -1)]
    assert sup.mode.face == -1 and sup.mode.contact
    brake, regrasp, hold = (t for t, _ in sup.history[4:])
    assert drive.released == [pytest.approx(regrasp)]
    assert regrasp - brake == pytest.approx(0.4, abs=DT)  # the least brake time
    assert hold - regrasp == pytest.approx(4 * 0.8, abs=DT)  # onto the bar on the last leg
    event = sup.regrasp_events[-1]
    assert (event["requested_s"], event["released_s"]) == (round(brake, 3), round(regrasp, 3))
    assert sup.regrasps == 1
    # the plan clock stood still from the request until the new grasp's step
    assert sup.plan_time == pytest.approx(brake + DT)
    off_panel = [c.gripper_off_panel for c in commands]
    assert any(off_panel) and not off_panel[-1]


def test_no_bar_change_on_a_door_whose_far_face_has_no_handle():
    # [door] handles = "start_side": there is no bar to change to; the start-side grasp holds
    drive = Driver(handles="start_side")
    sup, world = drive.sup, drive.world
    world.face = 0.0  # where the bar change would start at once
    drive.run(lambda s: s.mode.phase is Phase.HOLD)
    drive.run(lambda s: s.mode.phase is Phase.RELEASE)  # the plan's release, at 10 s
    assert drive.t == pytest.approx(WINDOW[1], abs=2 * DT)
    assert sup.regrasps == 0 and Phase.BRAKE not in phases(sup)
    assert world.switches == [(True, 1), (False, 1)]  # grasped, released: the start-side bar


def test_a_bar_change_that_gives_up_closes_on_the_bar_when_the_gripper_gets_there():
    drive = Driver(regrasp_timeout=4.0)
    sup, world = drive.sup, drive.world
    world.face = 0.0
    drive.run(lambda s: s.mode.phase is Phase.REGRASP)
    world.gap = 1.0  # the gripper does not get to the other bar
    drive.run(lambda s: s.mode.phase is Phase.HOLD)
    assert "gave_up_s" in sup.regrasp_events[-1]
    assert not sup.mode.contact and world.switches[-1] == (False, 1)
    world.gap = 0.0
    drive.step()
    assert sup.mode.contact and world.switches[-1] == (True, -1)


@pytest.mark.parametrize(("rate", "released_after"), [(0.0, 0.0), (0.02, 0.0), (0.3, 0.6)])
def test_a_held_door_is_let_go_once_it_has_stopped(rate, released_after):
    """At the plan's release the hand holds on while the door still turns (the door coasted
    into the opening hand: scene-0006 under a 2-period delay, the gripper on the panel 0.16 s
    after the release), at most release_brake_max; the plan clock runs on meanwhile."""
    drive = Driver(regrasp=False)
    sup, world = drive.sup, drive.world
    drive.run(lambda s: s.mode.phase is Phase.HOLD)
    world.door_rate = lambda: rate
    drive.run(lambda s: s.mode.phase is Phase.RELEASE)
    assert sup.entered(Phase.RELEASE) == pytest.approx(WINDOW[1] + released_after, abs=2.5 * DT)
    assert sup.plan_time == pytest.approx(sup.entered(Phase.RELEASE), abs=2.5 * DT)
    assert world.switches == [(True, 1), (False, 1)]


def test_holding_on_never_delays_the_reach_for_the_next_contact():
    """A schedule whose next grasp is reached for (pregrasp_time) right after this one's
    backoff: the door still turns, yet the hand lets go when the plan says."""
    schedule = [(4.0, 8.0, 1), (12.0, 15.0, -1)]  # the next reach at 9 s, the backoff 1 s
    drive = Driver(window=schedule)
    sup, world = drive.sup, drive.world
    drive.run(lambda s: s.mode.phase is Phase.HOLD)
    world.door_rate = lambda: 0.3
    drive.run(lambda s: s.mode.phase is Phase.RELEASE)
    assert sup.entered(Phase.RELEASE) == pytest.approx(8.0, abs=1.5 * DT)
    world.door_rate = lambda: 0.0
    drive.run(lambda s: s.mode.phase is Phase.HOLD and s.mode.face == -1)
    assert sup.entered(Phase.APPROACH) is not None
