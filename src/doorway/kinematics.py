"""Kinematics of a plan: the exact motion between knots, sampling, and when the door moves.

One module owns how a plan moves for everything that executes, draws or exports it (the
reference the controllers track, the plots, the replays and the planner's record): between knots
the base follows the exact arc under the interval's constant body velocity and turn rate, the
door angle is linear. The verifier has its own copy of this on purpose (:mod:`doorway.verify`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .plan import Plan

Array = NDArray[np.float64]

DOOR_MOVING_TOL = 1e-6  # [rad] |d theta_door| (or [rad/s] |omega_door|) above which a step moves


def arc_displacement(
    theta0: ArrayLike, omega: ArrayLike, v_forward: ArrayLike, v_lateral: ArrayLike, tau: ArrayLike
) -> tuple[Array, Array]:
    """World displacement [m] after ``tau`` [s] at constant body velocity [m/s] and turn rate
    [rad/s] from heading ``theta0`` [rad] (broadcasts):
    ``tau * sinc(omega tau / 2) * R(theta0 + omega tau / 2) @ [v_forward, v_lateral]``."""
    half = 0.5 * np.asarray(omega, dtype=float) * tau
    scale = tau * np.sinc(half / np.pi)  # np.sinc(x) = sin(pi x) / (pi x)
    mid = np.asarray(theta0, dtype=float) + half
    c, s = np.cos(mid), np.sin(mid)
    return scale * (c * v_forward - s * v_lateral), scale * (s * v_forward + c * v_lateral)


def body_velocity(moved: ArrayLike, heading: float, dt: float) -> Array:
    """The constant body velocity (forward, lateral [m/s], yaw [rad/s]) that moves a base by the
    world-frame ``moved`` (dx, dy [m], dtheta [rad]) in ``dt`` [s], ending at ``heading``
    [rad]: the inverse of :func:`arc_displacement` (the displacement turned into the frame of
    the mean heading, its chord lengthened to the arc)."""
    dx, dy, turn = (float(v) for v in moved)
    half = 0.5 * turn
    mid = heading - half
    c, s = math.cos(mid), math.sin(mid)
    scale = dt * float(np.sinc(half / np.pi))  # chord length per unit speed, as arc_displacement
    return np.array([(c * dx + s * dy) / scale, (-s * dx + c * dy) / scale, turn / dt])


def sample(plan: Plan, substeps: int) -> tuple[Array, Array, Array, Array, Array]:
    """``(t, x, y, theta_base, theta_door)`` on ``substeps`` points per interval plus the last
    knot; ``out[i][::substeps]`` are the knots (a knot that does not follow its predecessor's
    controls shows as a jump)."""
    if plan.n_steps < 1 or substeps < 1:
        return (
            plan.t.copy(),
            plan.x.copy(),
            plan.y.copy(),
            plan.theta_base.copy(),
            plan.theta_door.copy(),
        )
    frac = np.arange(int(substeps)) / int(substeps)
    tau = np.diff(plan.t)[:, None] * frac  # [s] (N, S)
    vf, vl = plan.body_velocity
    om = plan.controls["omega_base"][:, None]
    th0 = plan.theta_base[:-1, None]
    dx, dy = arc_displacement(th0, om, vf[:, None], vl[:, None], tau)
    door0 = plan.theta_door[:-1, None]
    door = door0 + (plan.theta_door[1:, None] - door0) * frac

    def join(inner: Array, last: float) -> Array:
        return np.append(inner.ravel(), last)

    return (
        join(plan.t[:-1, None] + tau, plan.t[-1]),
        join(plan.x[:-1, None] + dx, plan.x[-1]),
        join(plan.y[:-1, None] + dy, plan.y[-1]),
        join(th0 + om * tau, plan.theta_base[-1]),
        join(door, plan.theta_door[-1]),
    )


def door_moving(plan: Plan) -> NDArray[np.bool_]:
    """(N,) whether the door moves in each interval (by its knots or its rate)."""
    step = np.abs(np.diff(plan.theta_door))
    rate = np.abs(plan.controls["omega_door"])
    return (step > DOOR_MOVING_TOL) | (rate > DOOR_MOVING_TOL)


def moving_runs(moving: ArrayLike) -> list[tuple[int, int]]:
    """Runs of consecutive True intervals as (first knot, last knot) pairs."""
    m = np.asarray(moving, dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], m.astype(int), [0]])))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def door_motion_window(plan: Plan) -> tuple[float, float] | None:
    """(first, last) time [s] the plan moves the door, or None if it never does."""
    runs = moving_runs(door_moving(plan))
    if not runs:
        return None
    return float(plan.t[runs[0][0]]), float(plan.t[runs[-1][1]])


def unwrap_near(angle: float, reference: float) -> float:
    """``angle`` [rad] shifted by a multiple of 2 pi to lie within pi of ``reference``."""
    a = float(angle) - float(reference)
    return reference + -((-a + math.pi) % (2.0 * math.pi) - math.pi)  # wrap_angle, on floats
