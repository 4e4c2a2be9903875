"""The coupled robot-door model of the paper (eq. 1), for a unicycle or an omnidirectional base.

State ``x = [x, y, theta_base, theta_door]``; input ``u = [v, omega_base, omega_door]`` (unicycle)
or ``u = [vx, vy, omega_base, omega_door]`` (omni, body-frame velocities). The door is a single
integrator. Two discretisations are offered:

- :meth:`CoupledModel.euler_step`: the paper's ``x_{k+1} = x_k + f(x_k, u_k) dt``.
- :meth:`CoupledModel.exact_step`: exact integration with the input held over the step, so the
  base moves on a circular arc and a unicycle never slips sideways between knots. This is the
  default (see docs/formulation.md for why).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..plan import CONTROL_NAMES

_SMALL_ANGLE = 1e-4  # [rad] below this, sinc uses its Taylor series


def sinc(a: ca.SX) -> ca.SX:
    """sin(a)/a, smooth and finite at a = 0 (both branches of the switch stay finite)."""
    small = ca.fabs(a) < _SMALL_ANGLE
    safe = ca.if_else(small, 1.0, a)
    return ca.if_else(small, 1.0 - a**2 / 6.0 + a**4 / 120.0, ca.sin(safe) / safe)


@dataclass(frozen=True)
class CoupledModel:
    """Coupled base + door kinematics (paper eq. 1 with the door as a single integrator)."""

    drive: str  # "unicycle" or "omni"

    nx = 4

    @property
    def control_names(self) -> tuple[str, ...]:
        return CONTROL_NAMES[self.drive]

    @property
    def nu(self) -> int:
        return len(self.control_names)

    def body_velocity(self, u: ca.SX) -> tuple[ca.SX, ca.SX]:
        """(forward, lateral) body-frame velocity [m/s]."""
        if self.drive == "unicycle":
            return u[0], 0.0
        return u[0], u[1]

    def turn_rate(self, u: ca.SX) -> ca.SX:
        return u[self.nu - 2]

    def door_rate(self, u: ca.SX) -> ca.SX:
        return u[self.nu - 1]

    def continuous(self, x: ca.SX, u: ca.SX) -> ca.SX:
        """x_dot = f(x, u) (paper eq. 1, with delta_door = 1)."""
        vf, vl = self.body_velocity(u)
        c, s = ca.cos(x[2]), ca.sin(x[2])
        return ca.vertcat(c * vf - s * vl, s * vf + c * vl, self.turn_rate(u), self.door_rate(u))

    def euler_step(self, x: ca.SX, u: ca.SX, dt: ca.SX | float) -> ca.SX:
        """The paper's forward-Euler step."""
        return x + dt * self.continuous(x, u)

    def exact_step(self, x: ca.SX, u: ca.SX, dt: ca.SX | float) -> ca.SX:
        """Exact step under constant u: the base moves on an arc of turning angle omega*dt."""
        vf, vl = self.body_velocity(u)
        w = self.turn_rate(u)
        half = 0.5 * w * dt
        scale = dt * sinc(half)
        mid = x[2] + half
        c, s = ca.cos(mid), ca.sin(mid)
        return ca.vertcat(
            x[0] + scale * (c * vf - s * vl),
            x[1] + scale * (s * vf + c * vl),
            x[2] + w * dt,
            x[3] + self.door_rate(u) * dt,
        )

    def step_function(self, method: str) -> ca.Function:
        """CasADi function ``F(x, u, dt) -> x_next`` for ``method`` "euler" or "exact"."""
        x, u, dt = ca.SX.sym("x", self.nx), ca.SX.sym("u", self.nu), ca.SX.sym("dt")
        step = self.exact_step if method == "exact" else self.euler_step
        return ca.Function(
            f"{method}_step", [x, u, dt], [step(x, u, dt)], ["x", "u", "dt"], ["x_next"]
        )
