"""Hold compliance: the arm gives way to the handle along the directions the hinge holds.

A held handle can only move on the circle about the hinge. Whatever the arm's targets ask for
along the panel (towards or away from the hinge) or up and down, the hinge resists, and with
position servos behind a stiff arm a few millimetres of disagreement is tens of newtons in the
grasp: measured on ``examples/husky/husky-push.toml`` the grasp carried 63 N at p95 (64 N
radial, 3-7 N along the door's motion, 10 N vertical), on husky-pull 80 N, against the 2-5 N
the door itself needs. A gripper that slips above 60 N (the ``slip`` fault) lost half the
scenes of ``bench --simulate`` to it.

Door-opening systems hold doors compliantly for this reason: along the directions the door
constrains the hand is force-controlled, along the direction it moves the door it is
position-controlled (the natural and artificial constraints of hybrid force/position control;
on a position-controlled arm, an admittance on the grip target). Here the hand's target moves
by ``compliance`` [m/N] times the force the handle puts on the hand, projected on the panel's
radial direction (from the hinge to the grip, in the floor plane) and the vertical, through a
first-order filter of time constant ``time_constant`` [s], at most ``max_offset`` [m] from the
supervisor's target. The force is the grasp's (:meth:`doorway.world.World.grasp_wrench`,
standing in for a wrist force/torque sensor); the hinge is the scene's (the robot's belief:
under a hinge fault the direction is off by the fault's angle). Along the door's motion nothing
changes: the plan's opening is tracked as before.

With a servo stiffness ``K`` [N/m] at the hand the residual force falls to about
``1 / (1 + K * compliance)`` of the stiff arm's; the filter keeps the loop, which closes through
the IK, the servos and the grasp, stable (each period moves ``dt / time_constant`` of the way).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ComplianceSettings:
    """How far and how fast the held hand yields to the hinge's reaction (0 compliance: stiff)."""

    compliance: float = 5e-4  # [m/N] target offset per newton, radial and vertical
    time_constant: float = 0.4  # [s] first-order filter of that offset
    max_offset: float = 0.03  # [m] largest offset from the supervisor's target


class HoldCompliance:
    """The admittance on the held grip target (see the module's docstring); one per run.

    ``dt`` [s] is the control period; :meth:`update` once per held period, :meth:`reset` when
    the hand lets go.
    """

    def __init__(self, settings: ComplianceSettings, dt: float) -> None:
        self.s = settings
        self.dt = dt
        self.offset = np.zeros(3)  # [m] added to the grip target (world frame)

    def reset(self) -> None:
        self.offset = np.zeros(3)

    def update(self, force: np.ndarray, grip: np.ndarray, hinge: np.ndarray) -> np.ndarray:
        """The offset [m] for this period from the ``force`` [N] on the hand (world frame), the
        ``grip`` point's position [m] and the ``hinge`` [m] (x, y)."""
        s = self.s
        if s.compliance <= 0.0:
            return self.offset
        radial = np.asarray(grip[:2], dtype=float) - np.asarray(hinge[:2], dtype=float)
        length = float(np.linalg.norm(radial))
        if length < 1e-6:
            return self.offset
        radial /= length
        f = np.asarray(force, dtype=float)
        along = float(f[:2] @ radial)
        wanted = s.compliance * np.array([along * radial[0], along * radial[1], f[2]])
        a = min(1.0, self.dt / s.time_constant) if s.time_constant > 0 else 1.0
        offset = self.offset + a * (wanted - self.offset)
        norm = float(np.linalg.norm(offset))
        if norm > s.max_offset:
            offset *= s.max_offset / norm
        self.offset = offset
        return offset
