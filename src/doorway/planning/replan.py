"""Receding-horizon replanning: the rest of a plan re-solved from a measured state.

At plan time ``t`` the robot measures its base pose and the door's angle. :class:`Replanner`
solves the same NLP as the plan (the same structure, so the same compiled solver) over what is
left: ``N`` knots over ``[t, T]``, knot 0 the measured state (``start`` and ``door_start`` are
parameters), the contact moved onto the new knots: its rows (reach, arm, contact side) on
knots that cover the executor's contact, the door's motion on steps inside it (the executor's
schedule does not change), warm-started from the current plan
sampled on the new knots, with Fatrop started warm. The result is verified
(:func:`doorway.verify` with the measured door angle at knot 0) before it is offered; a failed
solve or verification is reported and the old plan kept.

Replanned: plans of one contact on fixed steps (``objective = "effort"``, no contact switch),
from the approach to 1 s before the end of the contact, when the base or the door is off the
plan (:meth:`Replanner.due`). Not replanned: a contact switch (its pieces'
steps are decision variables), and the way on after the last contact (the base tracker
follows the plan there).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from ..contacts import Contact
from ..plan import CONTROL_NAMES, Plan
from ..reference import Reference
from ..scene import Pose, Scene
from ..verify import verify
from .formulation import FORMULATIONS, RELEASE_TIME
from .guess import Guess, GuessContact
from .solvers import BACKENDS, solve_nlp
from .transcription import build_nlp


@dataclass(frozen=True)
class ReplanSettings:
    """How often and how hard the rest of the plan is re-solved."""

    period: float = 0.2  # [s] of plan time between two re-solves (5 Hz)
    max_iterations: int = 9  # [-] Fatrop's cap per re-solve. 12 until 2026-12-25: side by side on
    # bench --simulate --n 100 × seven fault groups, 9 had the same outcomes (one more success,
    # seed-0 scene-0040 under a 2-period delay), 37 % of the re-solves rejected against 33 %,
    # and the median of the runs' re-solve p95 at 10.0 ms against 10.9 (a re-solve that runs
    # to the cap is the slowest kind: 1-1.5 ms an iteration on the larger NLPs)
    tolerance: float = 1e-4  # [-] the NLP tolerance (the planner's quick attempt's)
    feasible: float = 1e-4  # [-] a re-solve stopped at the cap with no row violated by more
    # is verified all the same (a plan need not be optimal, only verified)
    least_time_left: float = 1.0  # [s] no re-solve closer than this to the contact's end
    base_error: float = 0.03  # [m] a re-solve is due when the base is this far off the plan ...
    door_error: float = 0.05  # [rad] ... or the door this far off it (0 and 0: at every period)


@dataclass(frozen=True)
class Replan:
    """One re-solve: when, how long, and whether its plan was taken."""

    t: float  # [s] plan time it starts from
    accepted: bool
    solve_time_s: float  # [s] NLP numbers and the solve
    verify_time_s: float  # [s]
    iterations: int
    reason: str  # "" when accepted; else why the old plan was kept


def replannable(scene: Scene, plan: Plan) -> str:
    """Why ``plan`` cannot be replanned ("" when it can)."""
    if plan.status != "solved":
        return "the plan is not solved"
    if plan.formulation != "robust":
        return f"the {plan.formulation} formulation has no contact phases"
    if scene.planner.objective != "effort":
        return "objective = 'time' makes the pieces' steps decision variables"
    if len(plan.contacts) != 1:
        return "a contact switch's pieces' steps are decision variables"
    return ""


class Replanner:
    """Re-solves the rest of ``plan`` (see the module docstring); ``solve`` per measurement."""

    def __init__(self, scene: Scene, plan: Plan, settings: ReplanSettings | None = None) -> None:
        why = replannable(scene, plan)
        if why:
            raise ValueError(f"plan '{plan.scene}' cannot be replanned: {why}")
        self.scene, self.settings = scene, settings or ReplanSettings()
        self.form = FORMULATIONS[plan.formulation]
        attempts = plan.solver.get("attempts") or [{}]
        if not attempts[-1].get("midpoint_clearance", True):  # as the attempt that made it
            self.form = replace(self.form, midpoint_clearance=False)
        (self.contact,) = plan.contacts
        self.steps = len(plan.t) - 1
        self.end = float(plan.t[-1])
        self.held_after = 0.0  # [s] a pull's release: the base stands still this long after it
        if plan.door_type == "pull":
            dt = self.end / self.steps
            self.held_after = min(math.ceil(RELEASE_TIME / dt - 1e-9), self.steps // 4) * dt
        self.log: list[Replan] = []

    def due(
        self, t: float, pose: tuple[float, float, float], current: Reference | None = None,
        door: float | None = None,
    ) -> bool:  # fmt: skip
        """A re-solve is due at plan time ``t`` [s] with the base at ``pose``: its period has
        passed since the last one, enough of the contact is left, the base is still on the
        start's side of the wall (the planner and the verifier tell a push from a pull by the
        start's side) and, given the executed plan's ``current`` reference and the measured
        ``door`` angle [rad], the base or the door is off that plan by its threshold."""
        if t > self.contact.t_end - self.settings.least_time_left:
            return False
        if self.scene.side_of_wall((pose[0], pose[1])) * self.scene.start_side <= 0.0:
            return False
        if self.log and t < self.log[-1].t + self.settings.period - 1e-9:
            return False
        if current is None or door is None:
            return True
        s, ref = self.settings, current.at(t)
        off = math.hypot(pose[0] - ref.x, pose[1] - ref.y)
        return off >= s.base_error or abs(door - ref.door) >= s.door_error

    def solve(self, t: float, current: Plan, pose: tuple[float, float, float],
              door: float) -> Plan | None:  # fmt: skip
        """The rest of the plan from plan time ``t`` [s], the measured base ``pose`` (x, y [m],
        heading [rad]) and ``door`` angle [rad]; ``current`` is the plan being executed (its
        times from the original's t = 0). Returns the new plan with its times from t = 0 of the
        original (so it replaces ``current`` on the same clock), or None (the old plan is kept;
        :attr:`log` says why)."""
        t0 = time.perf_counter()
        d = self.scene.door  # a measurement a hair past closed or open is at the stop
        door = min(max(door, min(d.closed_angle, d.open_angle)), max(d.closed_angle, d.open_angle))
        guess = self._guess(t, current, pose, door)
        x, y, heading, _ = guess.states[0]
        scene = self._scene(t, (x, y, heading))
        nlp = build_nlp(scene, guess, self.form)
        s = self.settings
        backend = "fatrop" if "fatrop" in BACKENDS else "ipopt"
        result = solve_nlp(nlp, backend, s.max_iterations, warm=True, tolerance=s.tolerance)
        knots, states, controls = nlp.unpack(result.w)
        solved = time.perf_counter() - t0 - result.build_time_s  # the solver's one-time build
        # (its first use with these options, once per structure and process) is not a re-solve's
        usable = result.found or (  # stopped early at a feasible point: the verifier decides
            bool(np.all(np.isfinite(result.w))) and result.max_constraint_violation <= s.feasible
        )
        if not usable:
            why = (f"{result.return_status} (cap {s.max_iterations} iterations; largest "
                   f"violation {result.max_constraint_violation:.2g} in "
                   f"'{result.worst_constraint}')")  # fmt: skip
            self._note(t, False, solved, 0.0, result.iterations, why)
            return None
        (c,) = guess.contacts
        new = Plan(
            scene=current.scene, status="failed", drive=current.drive,
            door_type=current.door_type, t=knots, x=states[:, 0], y=states[:, 1],
            theta_base=states[:, 2], theta_door=states[:, 3],
            controls={k: controls[:, i] for i, k in enumerate(CONTROL_NAMES[current.drive])},
            formulation=current.formulation, solver=result.as_dict(), robot=current.robot,
            contacts=(Contact(float(knots[c.first]), float(knots[c.last]), self.contact.mode,
                              self.contact.face, self.contact.distance),),
        )  # fmt: skip
        tv = time.perf_counter()
        report = verify(scene, new, door_start=door)
        checked = time.perf_counter() - tv
        if not report.ok:
            self._note(t, False, solved, checked, result.iterations, report.failure_reason())
            return None
        self._note(t, True, solved, checked, result.iterations, "")
        new.status = "solved"
        return _shifted(new, t)

    def _note(self, t, ok, solved, checked, iterations, reason) -> None:
        self.log.append(Replan(float(t), ok, solved, checked, int(iterations), reason))

    def _scene(self, t: float, pose: tuple[float, float, float]) -> Scene:
        """The scene of the rest: the measured start, the time that is left."""
        planner = replace(self.scene.planner, duration=self.end - t)
        start = Pose(float(pose[0]), float(pose[1]), float(pose[2]))
        return replace(self.scene, start=start, planner=planner)

    def _guess(self, t: float, current: Plan, pose, door: float) -> Guess:
        """``current`` sampled on the new knots from ``t`` (knot 0 the measured state) and the
        contact moved onto them inside its old times."""
        n = self.steps
        dt = (self.end - t) / n
        knots = t + dt * np.arange(n + 1)
        ref = Reference(current)
        on = ref.at_times(knots)
        states = np.column_stack([on.x, on.y, on.theta, on.door])
        turn = math.remainder(pose[2] - states[0, 2], 2.0 * math.pi)  # unwrapped as the plan
        offset = np.array([pose[0] - states[0, 0], pose[1] - states[0, 1], turn])
        fade = np.clip(1.0 - np.arange(n + 1) / max(n // 4, 1), 0.0, 1.0)  # back onto the plan
        states[:, :3] += fade[:, None] * offset
        states[0, 3] = door
        mid = ref.at_times(knots[:-1] + 0.5 * dt)
        if current.drive == "unicycle":
            controls = np.column_stack([mid.forward, mid.omega, mid.omega_door])
        else:
            controls = np.column_stack([mid.forward, mid.lateral, mid.omega, mid.omega_door])
        c = self.contact
        # the contact's rows (reach, arm) over knots that cover the executor's contact, the
        # door's motion on steps inside it (the supervisor holds the handle over its own times)
        first = max(0, math.floor((c.t_start - t) / dt + 1e-9))
        last = min(n, max(first + 1, math.ceil((c.t_end - t) / dt - 1e-9)))
        move_first = min(max(0, math.ceil((c.t_start - t) / dt - 1e-9)), last - 1)
        move_last = max(move_first + 1, math.floor((c.t_end - t) / dt + 1e-9))
        hold = 0  # a pull's standing still: to the end of the plan's own, at least
        if self.held_after:
            hold = min(math.ceil((c.t_end + self.held_after - t) / dt - 1e-9) - last, n - last)
        contact = GuessContact(first, last, c.mode, c.face, max(hold, 0),
                               (move_first, move_last))  # fmt: skip
        phases = (first, last - first, n - last)
        return Guess(states, controls, knots - t, phases, hold, (contact,))


def _shifted(plan: Plan, t: float) -> Plan:
    """``plan`` with its times moved on by ``t`` [s] (its contact's too)."""
    contacts = tuple(replace(c, t_start=c.t_start + t, t_end=c.t_end + t) for c in plan.contacts)
    return replace(plan, t=plan.t + t, contacts=contacts)
