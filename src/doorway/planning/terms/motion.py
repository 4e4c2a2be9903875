"""Terms of the coupled robot-door motion: dynamics, the start, the door's range, the speed.

The dynamics rows come first in every stage with an input (they close the gap to the next
stage, as a stage-wise solver expects). With the phases of the robust formulation the opening
fraction sigma has no variable bounds; sigma = 0 at the start, 1 at the end and its range where
the door moves are rows instead (see :func:`doorway.planning.transcription.template`).
"""

from __future__ import annotations

import math

import casadi as ca

from ..formulation import REACH_TIME, RELEASE_TIME
from .base import FIRST, LAST, MIDDLE, STEPS, Param, SceneData, Stage, Term, constraint

START = Param("start", 3, lambda d: [d.scene.start.x, d.scene.start.y, d.scene.start.heading])
INV_SWING = Param("inv_swing", 1, lambda d: 1.0 / d.scene.door.swing)


def piece_counts(pieces: int) -> Param:
    """The steps of each piece of the guess (Guess.pieces), ``pieces`` of them."""
    return Param("piece_counts", pieces, lambda d: [float(n) for n in d.guess.pieces])


# the least time the robot needs in a piece of the schedule (Guess.piece_kinds) [s]: the arm
# reaches the first contact, lets go of a contact, and reaches the next one from stowed
PIECE_LEAST_TIME = {"approach": REACH_TIME, "release": RELEASE_TIME, "transit": REACH_TIME}


# in a contact switch, pieces that may stretch but not shrink below the guess's time: the
# guess gives each swing its time at SWITCH_DOOR_RATE of the door's rate limit, and the way round
# the free edge the drive at nominal speed and then REACH_TIME (the arm stays stowed while the
# base goes round). Squeezed to the times above, 3 of 54 forced pushes of benchmarks/pushes.py
# that had succeeded failed in physics (the arm reaching round the edge as the base drove, a
# swing pushed faster than the door followed)
GUESS_PACED = ("contact", "transit")


def _piece_needs(d: SceneData) -> list[float]:
    """Per piece, the least duration as the row ``count * tau >= least`` in units of T / N:
    (count, least), the count at least 1 (a row of an empty piece stays a row)."""
    dt = d.scene.planner.duration / d.scene.planner.steps
    switch = len(d.guess.schedule) > 1
    rows = []
    for n, kind in zip(d.guess.pieces, d.guess.piece_kinds, strict=True):
        least = PIECE_LEAST_TIME.get(kind, 0.0) / dt
        if switch and kind in GUESS_PACED:
            least = max(least, float(n))  # tau >= 1
        rows += [max(n, 1), least]
    return rows


def _dynamics(s: Stage, p) -> ca.SX:
    """x_{k+1} - F(x_k, u_k): the model's step, sigma integrated in units of the swing."""
    nxt = s.step(s.xp, s.uk, s.dt)
    x_next = ca.vertcat(nxt[:3], s.x[3] + s.dt * s.model.door_rate(s.uk) * p["inv_swing"])
    # the constant states (the pieces' steps tau, a push's point s_push; none when nx is 4)
    x_next = ca.vertcat(x_next, s.x[s.model.nx :])
    return s.x_next - x_next


def steps_total(s: Stage, p) -> ca.SX:
    """The plan's duration in units of T / N: piece counts times the pieces' steps tau."""
    return s.shared("duration", lambda: ca.dot(p["piece_counts"], s.tau))


DYNAMICS = constraint("dynamics", _dynamics, 0.0, 0.0, STEPS, [INV_SWING])
START_POSE = constraint("start", lambda s, p: s.x[:3] - p["start"], 0.0, 0.0, [FIRST], [START])
# sigma at the start: 0 (closed) for a plan, the measured opening for a replan from a door that
# is part-open (doorway.planning.replan: the guess starts at the measured state)
DOOR_START = Param(
    "door_start",
    1,
    lambda d: min(max((d.guess.states[0, 3] - d.scene.door.closed_angle) / d.scene.door.swing,
                      0.0), 1.0),
)  # fmt: skip
DOOR_CLOSED = constraint(
    "door_closed", lambda s, p: s.x[3] - p["door_start"], 0.0, 0.0, [FIRST], [DOOR_START]
)
DOOR_OPEN = constraint("door_open", lambda s, p: s.x[3] - 1.0, 0.0, 0.0, [LAST])
# 0 <= sigma <= 1 where the door moves (held, the row is 0: the middle of its range)
DOOR_RANGE = constraint(
    "door_range", lambda s, p: s.x[3] - 0.5, -0.5, 0.5, [MIDDLE], phase="manipulate_interior"
)
# omni: vx^2 + vy^2 <= v_max^2 (both scaled by v_max)
SPEED = constraint("speed", lambda s, p: s.u[0] ** 2 + s.u[1] ** 2, -math.inf, 1.0, STEPS)


def piece_times(pieces: int) -> Term:
    """With free piece steps: each piece lasts at least what the robot needs in it
    (PIECE_LEAST_TIME), one row per piece."""
    needs = Param("piece_needs", 2 * pieces, _piece_needs)

    def rows(s: Stage, p) -> ca.SX:
        v = ca.reshape(p["piece_needs"], 2, pieces)
        return v[0, :].T * s.tau - v[1, :].T

    return constraint("piece_times", rows, 0.0, math.inf, [FIRST], [needs])


def duration(steps: int, pieces: int, exact: bool) -> Term:
    """The plan's duration: at most T = ``steps`` T / N (objective = "time", costed: costs.time)
    or exactly T (the pieces of a switch share the fixed duration)."""
    upper = float(steps)
    lower = upper if exact else 0.0
    return constraint("duration", steps_total, lower, upper, [FIRST], [piece_counts(pieces)])
