"""Cost terms and the goal: effort, duration, and the terminal cost or goal box.

The paper's terminal cost is ``(x_N - x_goal)' Q_f (x_N - x_goal)``; the robust formulation holds
the position in a box of half-width GOAL_BOX instead and costs the heading error and the miss.
"""

from __future__ import annotations

import casadi as ca

from ..formulation import GOAL_BOX, Weights
from .base import FIRST, LAST, STEPS, Param, Stage, Term, constraint, cost
from .motion import piece_counts, steps_total

GOAL = Param(  # x, y, heading (unwrapped near the guess's end), open door angle
    "goal",
    4,
    lambda d: [d.scene.goal.x, d.scene.goal.y, d.goal_heading, d.scene.door.open_angle],
)


def effort(weights: Weights, drive: str) -> Term:
    """u' R u on every step, weighted by the step's length (the door rate is costed on every
    step, so it is 0 where the door is held)."""
    R = list(weights.effort)
    if drive == "omni":
        R = [R[0], weights.effort_omni_lateral, R[1], R[2]]
    R_dm = ca.DM(R)

    def quadratic_effort(s: Stage, p) -> ca.SX:
        u_cost = s.u * p["control_limits"]
        return s.rel * ca.dot(R_dm * u_cost, u_cost)

    return cost("effort", quadratic_effort, STEPS)


def time(weights: Weights, pieces: int) -> Term:
    """objective = "time": the plan's duration, ``weights.time`` per second."""
    return cost(
        "time",
        lambda s, p: weights.time * p["dt_nominal"] * steps_total(s, p),
        [FIRST],
        [piece_counts(pieces)],
    )


def terminal_quadratic(weights: Weights) -> Term:
    """The paper's (x_N - x_goal)' Q_f (x_N - x_goal)."""

    def quadratic(s: Stage, p) -> ca.SX:
        err = s.xp - p["goal"]
        return ca.dot(ca.DM(weights.terminal) * err, err)

    return cost("terminal", quadratic, [LAST], [GOAL])


GOAL_POSITION = constraint(
    "goal", lambda s, p: s.xp[:2] - p["goal"][:2], -GOAL_BOX, GOAL_BOX, [LAST], [GOAL]
)


def terminal_heading(weights: Weights) -> Term:
    """(1 - cos) of the heading error at the last knot."""
    return cost(
        "terminal_heading",
        lambda s, p: weights.terminal_heading * (1.0 - ca.cos(s.xp[2] - p["goal"][2])),
        [LAST],
        [GOAL],
    )


def terminal_position(weights: Weights) -> Term:
    """The squared miss of the goal position inside the box."""

    def miss_sq(s: Stage, p) -> ca.SX:
        miss = s.xp[:2] - p["goal"][:2]
        return weights.terminal_position * ca.dot(miss, miss)

    return cost("terminal_position", miss_sq, [LAST], [GOAL])
