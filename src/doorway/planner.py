"""The planner: scene -> initial guess -> NLP -> solver -> plan -> independent verification."""

from __future__ import annotations

import time
from dataclasses import replace

from .exceptions import DoorwayError, PlanningError
from .formulation import FORMULATIONS, Formulation
from .initial_guess import straight_line_guess, three_phase_guess, unwrap_near
from .plan import CONTROL_NAMES, Plan
from .scene import Scene
from .solvers import solve_nlp
from .transcription import build_nlp
from .verify import verify


def plan(
    scene: Scene,
    *,
    formulation: str | Formulation | None = None,
    solver: str | None = None,
    verbose: bool = False,
) -> Plan:
    """Plan approach, opening and traversal of the door in ``scene``.

    Returns a :class:`Plan` whose ``status`` is ``"solved"`` only when the solver converged **and**
    :func:`doorway.verify` passed; otherwise ``"failed"`` with the reason in ``message``.
    ``formulation`` is "robust" (default), "paper", or a :class:`Formulation`.
    """
    t0 = time.perf_counter()
    form = _formulation(formulation or scene.planner.formulation)
    backend = solver or scene.planner.solver
    controls_names = CONTROL_NAMES[scene.robot.drive]
    try:
        if form.guess == "three-phase":
            guess = three_phase_guess(scene)
        else:
            goal_heading = unwrap_near(scene.goal.heading, scene.start.heading)
            guess = straight_line_guess(scene, goal_heading)
        nlp = build_nlp(scene, guess, form)
        result = solve_nlp(nlp, backend, scene.planner.max_iterations, verbose)
    except PlanningError as exc:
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
            controls={k: [0.0] for k in controls_names},  # one empty interval
            solve_time_s=time.perf_counter() - t0,
            formulation=form.name,
            solver={"name": backend, "return_status": "not_run", "iterations": 0},
            message=str(exc),
        )
    t, states, controls = nlp.unpack(result.w)
    out = Plan(
        scene=scene.name,
        status="solved" if result.found else "failed",
        drive=scene.robot.drive,
        door_type=scene.door_type,
        t=t,
        x=states[:, 0],
        y=states[:, 1],
        theta_base=states[:, 2],
        theta_door=states[:, 3],
        controls={k: controls[:, i] for i, k in enumerate(controls_names)},
        formulation=form.name,
        solver=result.as_dict(),
    )
    out.solve_time_s = time.perf_counter() - t0
    report = verify(scene, out)
    out.verification = report.to_dict()
    if not result.found:
        out.message = (
            f"solver {result.name} did not converge: {result.return_status} after "
            f"{result.iterations} iterations (largest constraint violation "
            f"{result.max_constraint_violation:.2g} in '{result.worst_constraint}')"
        )
    elif not report.ok:
        out.status = "failed"
        out.message = f"plan failed verification: {report.failure_reason()}"
    return out


def _formulation(f: str | Formulation) -> Formulation:
    if isinstance(f, Formulation):
        return f
    if f not in FORMULATIONS:
        raise DoorwayError(f"formulation {f!r} is unknown; choose one of {', '.join(FORMULATIONS)}")
    return FORMULATIONS[f]


def with_planner(scene: Scene, **changes) -> Scene:
    """``scene`` with some [planner] settings changed (e.g. ``formulation="paper"``)."""
    return replace(scene, planner=replace(scene.planner, **changes))
