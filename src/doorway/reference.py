"""Reference: the plan's state and controls at any time, for the controllers that execute it.

Between knots the base moves exactly under the interval's constant controls (the same arcs the
verifier samples); the door angle is linear between its knots. Before ``t[0]`` the reference is
the first knot at rest, after ``t[N]`` the last knot at rest.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import kinematics
from .kinematics import arc_displacement
from .plan import Plan

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ReferencePoint:
    x: float  # [m]
    y: float  # [m]
    theta: float  # [rad] base heading (unwrapped, as in the plan)
    door: float  # [rad] absolute panel angle
    forward: float  # [m/s] body-frame forward velocity of the interval (vx for omni)
    lateral: float  # [m/s] body-frame lateral velocity (0 for a unicycle)
    omega: float  # [rad/s] base turn rate
    omega_door: float  # [rad/s]


@dataclass(frozen=True)
class ReferenceSamples:
    """:class:`ReferencePoint`'s quantities at many times, one array each (same units)."""

    x: Array
    y: Array
    theta: Array
    door: Array
    forward: Array
    lateral: Array
    omega: Array
    omega_door: Array

    def point(self, i: int) -> ReferencePoint:
        """The ``i``-th time's point."""
        return ReferencePoint(*(float(getattr(self, f.name)[i]) for f in fields(self)))


class Reference:
    """Samples a :class:`~doorway.plan.Plan` at arbitrary times."""

    def __init__(self, plan: Plan) -> None:
        self.plan = plan
        self.forward, self.lateral = plan.body_velocity
        self.omega = plan.controls["omega_base"]
        self.omega_door = plan.controls["omega_door"]

    @property
    def duration(self) -> float:
        return self.plan.duration

    def at(self, t: float) -> ReferencePoint:
        """The reference at time ``t`` [s] (the control loop's one point per period; the same
        numbers as :meth:`at_times`, without its arrays' overhead)."""
        p = self.plan
        if t <= p.t[0] or t >= p.t[-1]:
            k = 0 if t <= p.t[0] else -1
            return ReferencePoint(
                float(p.x[k]), float(p.y[k]), float(p.theta_base[k]), float(p.theta_door[k]),
                0.0, 0.0, 0.0, 0.0,
            )  # fmt: skip
        k = int(np.searchsorted(p.t, t, side="right") - 1)
        k = min(max(k, 0), p.n_steps - 1)
        tau = t - p.t[k]
        vf, vl, om = float(self.forward[k]), float(self.lateral[k]), float(self.omega[k])
        dx, dy = arc_displacement(p.theta_base[k], om, vf, vl, tau)
        frac = tau / (p.t[k + 1] - p.t[k])
        door = p.theta_door[k] + frac * (p.theta_door[k + 1] - p.theta_door[k])
        return ReferencePoint(
            float(p.x[k] + dx),
            float(p.y[k] + dy),
            float(p.theta_base[k] + om * tau),
            float(door),
            vf,
            vl,
            om,
            float(self.omega_door[k]),
        )

    def at_times(self, t: ArrayLike) -> ReferenceSamples:
        """The reference at every time of ``t`` [s] (a sequence, or one time) at once: one
        array per quantity, as long as ``t``."""
        p = self.plan
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if p.n_steps < 1:  # one knot: at rest on it
            k0 = np.zeros(t.shape, dtype=int)
            zero = np.zeros(t.shape)
            return ReferenceSamples(p.x[k0], p.y[k0], p.theta_base[k0], p.theta_door[k0],
                                    zero, zero.copy(), zero.copy(), zero.copy())  # fmt: skip
        k = np.clip(np.searchsorted(p.t, t, side="right") - 1, 0, p.n_steps - 1)
        moving = (t > p.t[0]) & (t < p.t[-1])  # at rest on the first knot before, last after
        rest = np.where(t <= p.t[0], 0, p.n_steps)
        tau = np.where(moving, t - p.t[k], 0.0)
        vf = np.where(moving, self.forward[k], 0.0)
        vl = np.where(moving, self.lateral[k], 0.0)
        om = np.where(moving, self.omega[k], 0.0)
        dx, dy = arc_displacement(p.theta_base[k], om, vf, vl, tau)
        with np.errstate(divide="ignore", invalid="ignore"):  # an empty interval is at rest
            frac = np.where(moving, tau / (p.t[k + 1] - p.t[k]), 0.0)
        door = p.theta_door[k] + frac * (p.theta_door[k + 1] - p.theta_door[k])
        return ReferenceSamples(
            x=np.where(moving, p.x[k] + dx, p.x[rest]),
            y=np.where(moving, p.y[k] + dy, p.y[rest]),
            theta=np.where(moving, p.theta_base[k] + om * tau, p.theta_base[rest]),
            door=np.where(moving, door, p.theta_door[rest]),
            forward=vf,
            lateral=vl,
            omega=om,
            omega_door=np.where(moving, self.omega_door[k], 0.0),
        )

    def door_motion_window(self) -> tuple[float, float] | None:
        """(first, last) time the plan moves the door, or None if it never does [s]."""
        return kinematics.door_motion_window(self.plan)
