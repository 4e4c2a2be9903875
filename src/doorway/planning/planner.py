"""The planner: scene -> initial guess -> NLP -> solver -> plan -> independent verification.

The robust formulation tries a short cascade of attempts and returns the first plan that both
converges and passes :func:`doorway.verify`:

1. a quick guess (1/16 of the arc search), Fatrop started warm (small barrier parameter), NLP
   tolerance 1e-4, clearance at the knots only (d_s covers the motion between them; the
   verifier checks it);
2. the same with the clearance also at every interval's midpoint;
3. the same guess, IPOPT started warm;
4. the thorough guess and IPOPT's default start;
5. the thorough guess from another random seed (another arc) and without the straight push of a
   long footprint (which does not depend on the seed), IPOPT's default start;
6. restarts: the thorough guess from ``RESTART_SEEDS`` (other arcs, no straight push), Fatrop
   started warm as in the first attempts (a fifth of IPOPT's time on these NLPs).

Scenes that verify in an earlier attempt never pay for the later ones.

On a pull door, when none of these verifies, the planner tries a *contact switch*
(:mod:`doorway.planning.switch_guess`): pull the start-side handle part-way, let go, go round
the free edge and open the door on from its goal-side face (its handle, or a push when
``[door] handles = "start_side"``), at each of ``SWITCH_FRACTIONS`` of the swing with the
quick guess and Fatrop, then the thorough guess and IPOPT. ``[planner] contacts = "grasp"``
never switches, ``"switch"`` only switches.

That is ``solver = "auto"`` (the default); ``"ipopt"`` or ``"fatrop"`` uses that backend for every
attempt (attempts that would repeat an earlier one are skipped). The paper formulation makes one
attempt (straight-line guess, IPOPT defaults), as in the paper.
Every attempt is recorded in ``plan.solver["attempts"]`` and its time counts in
``plan.solve_time_s`` (all of it — guesses, NLP numbers, solver builds, solves — except the time
spent in the verifier, which is ``plan.solver["verify_time_s"]``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

from ..contacts import Contact, single_grasp
from ..exceptions import DoorwayError, PlanningError
from ..kinematics import door_motion_window, unwrap_near
from ..plan import CONTROL_NAMES, Plan
from ..scene import Scene
from ..verify import VerificationReport, verify
from .formulation import FORMULATIONS, Formulation
from .guess import Guess, straight_line_guess, three_phase_guess
from .solvers import BACKENDS, SolverResult, solve_nlp
from .switch_guess import SWITCH_FRACTIONS, switch_guess
from .transcription import build_nlp


@dataclass(frozen=True)
class Attempt:
    """One try of the cascade."""

    guess_effort: float  # [-] size of the arc search (1 = thorough)
    guess_seed: int
    warm: bool  # start IPOPT warm (trusting the guess)
    max_iterations: int | None = None  # cap below the scene's max_iterations (None: no cap)
    solver: str = "fatrop"  # backend under solver = "auto" (IPOPT when Fatrop is missing)
    tolerance: float = 1e-6  # the backend's overall NLP tolerance
    midpoint_clearance: bool = True  # False: clearance at the knots only (d_s covers the rest)
    straight_push: bool = True  # False: the guess leaves out the straight push (see guess.py)
    restart: bool = False  # a random restart: its failed plan and message replace an earlier
    # attempt's only when no earlier attempt made a plan (its guess failed)


_QUICK = Attempt(guess_effort=1 / 16, guess_seed=0, warm=True, max_iterations=300, tolerance=1e-4)
RESTART_SEEDS = (2, 3)  # the cascade's last attempts: random restarts of the thorough guess
CASCADE: tuple[Attempt, ...] = (
    replace(_QUICK, midpoint_clearance=False),
    _QUICK,
    Attempt(guess_effort=1 / 16, guess_seed=0, warm=True, max_iterations=300, solver="ipopt"),
    Attempt(guess_effort=1.0, guess_seed=0, warm=False, solver="ipopt"),
    Attempt(guess_effort=1.0, guess_seed=1, warm=False, solver="ipopt", straight_push=False),
    *(
        replace(_QUICK, guess_effort=1.0, guess_seed=k, straight_push=False, restart=True)
        for k in RESTART_SEEDS
    ),
)
# a pull with a contact switch, at each of SWITCH_FRACTIONS: the quick guess with Fatrop, then
# the thorough guess with IPOPT
SWITCH_CASCADE: tuple[Attempt, ...] = (
    _QUICK,
    Attempt(guess_effort=1.0, guess_seed=0, warm=False, solver="ipopt"),
)


# a pull door with a closer: the one grasp lets go in the pocket behind the open panel and a
# switch lets go to reach round the free edge, both while the base still has to pass the
# doorway, which the released panel swings shut across (docs/formulation.md, "Door closers")
PULL_CLOSER = (
    "a pull door with a closer ([door] closer_stiffness > 0) is not planned: one arm has to let "
    "go of the handle before the base has passed the doorway, and the closer swings the panel "
    "shut across it; hold the door open (closer_stiffness = 0) or plan it from the other side "
    "(a push)"
)


def backend_for(attempt: Attempt, choice: str) -> str:
    """The NLP backend of ``attempt`` when the scene asks for ``choice``."""
    if choice != "auto":
        return choice
    return attempt.solver if attempt.solver in BACKENDS else "ipopt"


def plan(
    scene: Scene,
    *,
    formulation: str | Formulation | None = None,
    solver: str | None = None,
    verbose: bool = False,
    cascade: tuple[Attempt, ...] | None = None,
) -> Plan:
    """Plan approach, opening and traversal of the door in ``scene``.

    Returns a :class:`Plan` whose ``status`` is ``"solved"`` only when the solver converged **and**
    :func:`doorway.verify` passed; otherwise ``"failed"`` with the reason in ``message``.
    ``formulation`` is "robust" (default), "paper", or a :class:`Formulation`.
    """
    t0 = time.perf_counter()
    form = _formulation(formulation or scene.planner.formulation)
    backend = solver or scene.planner.solver
    if form.guess == "straight":
        attempts: tuple[Attempt, ...] = (Attempt(0.0, 0, warm=False, solver="ipopt"),)
    else:
        attempts = cascade or CASCADE
    if form.reach == "phases" and scene.door_type == "pull" and scene.door.closer_stiffness > 0:
        out = _failed_plan(scene, form, backend_for(attempts[0], backend), PULL_CLOSER)
        out.solve_time_s = _since(t0)
        return out
    log: list[dict] = []
    out: Plan | None = None
    tried: dict[bool, Plan] = {}  # the last plan of the one grasp (False) and of the switch
    why: dict[bool, str] = {}  # and why each failed
    seen: set[tuple] = set()
    verify_s = 0.0  # [s] spent in the verifier (reported apart, not in solve_time_s)
    guesses: dict[tuple, Guess | PlanningError] = {}  # one search per schedule, effort, seed
    for fraction, attempt in _runs(scene, form, attempts):
        ta = time.perf_counter()
        gkey = (fraction, attempt.guess_effort, attempt.guess_seed, attempt.straight_push)
        if gkey not in guesses:
            try:
                guesses[gkey] = _guess(scene, form, attempt, fraction)
            except PlanningError as exc:
                guesses[gkey] = exc
                entry = {"guess": "failed", "message": str(exc), "time_s": _since(ta)}
                log.append(entry if fraction is None else {**entry, "switch_fraction": fraction})
        guess = guesses[gkey]
        switching = fraction is not None
        if isinstance(guess, PlanningError):  # failed above; later attempts on it are skipped
            if not attempt.restart or switching not in why:
                why[switching] = str(guess)
            continue
        name = backend_for(attempt, backend)
        form_k = form
        if form.midpoint_clearance and not attempt.midpoint_clearance:
            form_k = replace(form, midpoint_clearance=False)
        start = (guess.phases, guess.contacts, guess.states.tobytes(), attempt.warm,
                 attempt.max_iterations)  # fmt: skip
        key = (*start, name, attempt.tolerance, form_k)
        if key in seen:  # the same start as an earlier attempt: nothing new to learn
            continue
        seen.add(key)
        candidate, entry = _attempt(scene, form, form_k, guess, attempt, name, verbose)
        verify_s += entry["verify_time_s"]
        entry["time_s"] = _since(ta)
        if fraction is not None:
            entry["switch_fraction"] = fraction
        log.append(entry)
        if candidate.status == "solved":
            out = candidate
            break
        if not attempt.restart or switching not in tried:  # the main attempts' failure
            tried[switching] = candidate
            why[switching] = candidate.message
    if out is None:  # the one grasp's last plan; the switch's only when the grasp made none
        out = tried.get(False) or tried.get(True)
        if out is None:
            reason = why.get(False) or why[True]
            out = _failed_plan(scene, form, backend_for(attempts[0], backend), reason)
        if False in why and True in why:  # both failed: say why each did
            out.message = f"{why[False]}; with a contact switch: {why[True]}"
    out.solver["attempts"] = log
    out.solver["verify_time_s"] = verify_s
    out.solve_time_s = _since(t0) - verify_s
    return out


def _runs(
    scene: Scene, form: Formulation, attempts: tuple[Attempt, ...]
) -> list[tuple[float | None, Attempt]]:
    """(switch fraction, attempt) in the order they are tried: the one-grasp cascade (fraction
    None), then on a pull door in the robust formulation the switch cascade at each of
    SWITCH_FRACTIONS; ``[planner] contacts`` = "grasp" leaves out the switch, "switch" the one
    grasp (on a push door it changes nothing)."""
    grasp = [(None, a) for a in attempts]
    if form.guess != "three-phase" or scene.door_type != "pull":
        return grasp
    switch = [(f, a) for f in SWITCH_FRACTIONS for a in SWITCH_CASCADE]
    choice = scene.planner.contacts
    return grasp if choice == "grasp" else switch if choice == "switch" else grasp + switch


def _attempt(
    scene: Scene,
    form: Formulation,
    form_k: Formulation,
    guess: Guess,
    attempt: Attempt,
    name: str,
    verbose: bool,
) -> tuple[Plan, dict]:
    """One solve from ``guess`` and its verification: (plan, log entry)."""
    nlp = build_nlp(scene, guess, form_k)
    cap = scene.planner.max_iterations
    if attempt.max_iterations is not None:
        cap = min(cap, attempt.max_iterations)
    result = solve_nlp(nlp, name, cap, verbose, warm=attempt.warm, tolerance=attempt.tolerance)
    t, states, controls = nlp.unpack(result.w)
    pushed_at = nlp.push_distance(result.w)  # a push's point, when it is a decision variable
    candidate = _plan_record(scene, form, t, states, controls, result, guess, pushed_at)
    tv = time.perf_counter()
    report = verify(scene, candidate)
    verify_s = _since(tv)
    candidate.verification = report.to_dict()
    candidate.message = _failure_message(result, report)
    if result.found and report.ok:
        candidate.status = "solved"
    entry = _attempt_log(attempt, form_k, result, report, 0.0, verify_s)
    # a new structure's one-time costs: its solver's build (or load) and its template's
    # declaration, both once per structure and process
    entry["declare_time_s"] = nlp.declare_time_s
    entry["build_time_s"] += nlp.declare_time_s
    return candidate, entry


def _guess(scene: Scene, form: Formulation, attempt: Attempt, fraction: float | None) -> Guess:
    if fraction is not None:  # a pull with a contact switch at this part of the swing
        mode = "grasp" if scene.door.has_handle("goal_side") else "push"
        return switch_guess(scene, attempt.guess_effort, attempt.guess_seed, fraction, mode)
    if form.guess == "three-phase":
        return three_phase_guess(
            scene, attempt.guess_effort, attempt.guess_seed, attempt.straight_push
        )
    goal_heading = unwrap_near(scene.goal.heading, scene.start.heading)
    return straight_line_guess(scene, goal_heading)


def _plan_record(
    scene, form, t, states, controls, result: SolverResult, guess: Guess, pushed_at=None
) -> Plan:
    names = CONTROL_NAMES[scene.robot.drive]
    plan = Plan(
        scene=scene.name,
        status="failed",
        drive=scene.robot.drive,
        door_type=scene.door_type,
        t=t,
        x=states[:, 0],
        y=states[:, 1],
        theta_base=states[:, 2],
        theta_door=states[:, 3],
        controls={k: controls[:, i] for i, k in enumerate(names)},
        formulation=form.name,
        solver=result.as_dict(),
        robot=scene.robot.to_dict(),
    )
    if guess.contacts:  # the guess's schedule at the solution's knot times
        handle = scene.door.handle_distance
        plan.contacts = tuple(
            Contact(
                float(t[c.first]),
                float(t[c.last]),
                c.mode,
                c.face,
                pushed_at if c.mode == "push" and pushed_at is not None else handle,
            )
            for c in guess.contacts
        )
    else:  # the start-side handle held from the door's first motion to its last
        plan.contacts = single_grasp(door_motion_window(plan), scene.door.handle_distance)
    return plan


def _failure_message(result: SolverResult, report: VerificationReport) -> str:
    if not result.found:
        return (
            f"solver {result.name} did not converge: {result.return_status} after "
            f"{result.iterations} iterations (largest constraint violation "
            f"{result.max_constraint_violation:.2g} in '{result.worst_constraint}')"
        )
    if not report.ok:
        return f"plan failed verification: {report.failure_reason()}"
    return ""


def _attempt_log(
    attempt: Attempt,
    form: Formulation,
    result: SolverResult,
    report: VerificationReport,
    seconds: float,
    verify_s: float,
) -> dict:
    return {
        "guess_effort": attempt.guess_effort,
        "guess_seed": attempt.guess_seed,
        "straight_push": attempt.straight_push,
        "warm": attempt.warm,
        "solver": result.name,
        "midpoint_clearance": form.midpoint_clearance,  # of the NLP actually solved
        "return_status": result.return_status,
        "iterations": result.iterations,
        "verified": bool(report.ok),
        "build_time_s": result.build_time_s,
        "time_s": seconds,
        "verify_time_s": verify_s,
    }


def _failed_plan(scene: Scene, form: Formulation, backend: str, message: str) -> Plan:
    return Plan(
        scene=scene.name,
        status="failed",
        drive=scene.robot.drive,
        door_type=scene.door_type,
        t=[0.0, 0.0],
        x=[scene.start.x] * 2,
        y=[scene.start.y] * 2,
        theta_base=[scene.start.heading] * 2,
        theta_door=[scene.door.closed_angle] * 2,
        controls={k: [0.0] for k in CONTROL_NAMES[scene.robot.drive]},  # one empty interval
        formulation=form.name,
        solver={"name": backend, "return_status": "not_run", "iterations": 0},
        message=message,
        robot=scene.robot.to_dict(),
    )


def _since(t0: float) -> float:
    return time.perf_counter() - t0


def _formulation(f: str | Formulation) -> Formulation:
    if isinstance(f, Formulation):
        return f
    if f not in FORMULATIONS:
        raise DoorwayError(f"formulation {f!r} is unknown; choose one of {', '.join(FORMULATIONS)}")
    return FORMULATIONS[f]


def with_planner(scene: Scene, **changes) -> Scene:
    """``scene`` with some [planner] settings changed (e.g. ``formulation="paper"``)."""
    return replace(scene, planner=replace(scene.planner, **changes))
