"""Terms of the coupled robot-door motion: dynamics, the start, the door's range, the speed.

The dynamics rows come first in every stage with an input (they close the gap to the next
stage, as a stage-wise solver expects). With the phases of the robust formulation the opening
fraction sigma has no variable bounds; sigma = 0 at the start, 1 at the end and its range where
the door moves are rows instead (see :func:`doorway.planning.transcription.template`).
"""

from __future__ import annotations

import math

import casadi as ca

from ..formulation import REACH_TIME
from .base import FIRST, LAST, MIDDLE, STEPS, Param, Stage, Term, constraint

START = Param("start", 3, lambda d: [d.scene.start.x, d.scene.start.y, d.scene.start.heading])
INV_SWING = Param("inv_swing", 1, lambda d: 1.0 / d.scene.door.swing)
PHASE_COUNTS = Param("phase_counts", 3, lambda d: [float(n) for n in d.guess.phases])


def _dynamics(s: Stage, p) -> ca.SX:
    """x_{k+1} - F(x_k, u_k): the model's step, sigma integrated in units of the swing."""
    nxt = s.step(s.xp, s.uk, s.dt)
    x_next = ca.vertcat(nxt[:3], s.x[3] + s.dt * s.model.door_rate(s.uk) * p["inv_swing"])
    if s.free_phases:  # the phase steps tau are constant states
        x_next = ca.vertcat(x_next, s.x[s.model.nx :])
    return s.x_next - x_next


def steps_total(s: Stage, p) -> ca.SX:
    """The plan's duration in units of T / N: phase counts times the phase steps tau."""
    return s.shared("duration", lambda: ca.dot(p["phase_counts"], s.x[s.model.nx :]))


DYNAMICS = constraint("dynamics", _dynamics, 0.0, 0.0, STEPS, [INV_SWING])
START_POSE = constraint("start", lambda s, p: s.x[:3] - p["start"], 0.0, 0.0, [FIRST], [START])
DOOR_CLOSED = constraint("door_closed", lambda s, p: s.x[3], 0.0, 0.0, [FIRST])
DOOR_OPEN = constraint("door_open", lambda s, p: s.x[3] - 1.0, 0.0, 0.0, [LAST])
# 0 <= sigma <= 1 where the door moves (held, the row is 0: the middle of its range)
DOOR_RANGE = constraint(
    "door_range", lambda s, p: s.x[3] - 0.5, -0.5, 0.5, [MIDDLE], phase="manipulate_interior"
)
# omni: vx^2 + vy^2 <= v_max^2 (both scaled by v_max)
SPEED = constraint("speed", lambda s, p: s.u[0] ** 2 + s.u[1] ** 2, -math.inf, 1.0, STEPS)


def _approach_steps(s: Stage, p) -> ca.SX:
    """The approach phase's duration in units of T / N: its count times its step tau."""
    return p["phase_counts"][0] * s.x[s.model.nx]


# with free phases: the approach lasts at least REACH_TIME (the arm reaches the handle first);
# in units of T / N, the core parameter dt_nominal
APPROACH_TIME = constraint(
    "approach_time",
    lambda s, p: _approach_steps(s, p) - REACH_TIME / p["dt_nominal"],
    0.0,
    math.inf,
    [FIRST],
    [PHASE_COUNTS],
)


def duration(steps: int) -> Term:
    """objective = "time": the duration is at most T = ``steps`` T / N (costed: costs.time)."""
    return constraint("duration", steps_total, 0.0, float(steps), [FIRST], [PHASE_COUNTS])
