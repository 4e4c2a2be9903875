"""Feedforward tracker: the plan's controls plus proportional feedback on the pose error.

A genuine, simple base controller with the interface of the base-tracking NMPC
(:mod:`doorway.base_tracker`), the :class:`doorway.tracker.Tracker` protocol:
``u, info = tracker.step(t, pose)``. ``doorway simulate`` uses it when asked
(``--tracker feedforward``) or when the NMPC tracker is not installed.

Unicycle: the classic Kanayama law on the error in the robot frame,
``v = v_r cos(e_theta) + k_x e_x`` and ``omega = omega_r + v_r (k_y e_y + k_theta sin e_theta)``
(plus ``k_theta`` on the heading when the reference stands still). Omni: the reference body
velocity turned into the robot's frame plus ``k_x e_x``, ``k_y e_y``, ``k_theta e_theta``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .plan import Plan
from .reference import Reference
from .tracker import TrackerInfo


@dataclass(frozen=True)
class FeedforwardSettings:
    rate_hz: float = 50.0  # [Hz] how often the command is recomputed
    k_x: float = 1.5  # [1/s] along-track gain
    k_y: float = 4.0  # [rad/m^2] cross-track gain (unicycle; omni uses k_x on both axes)
    k_theta: float = 2.5  # [1/s] heading gain
    max_speed: float = 1.0  # [m/s] command limit (Husky: 1.0 m/s)
    max_turn_rate: float = 2.0  # [rad/s] command limit


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class FeedforwardTracker:
    """Plan controls + proportional feedback; ``step`` returns (v, omega) or (vx, vy, omega).

    A :class:`doorway.tracker.Tracker`.
    """

    name = "feedforward"

    def __init__(self, plan: Plan, settings: FeedforwardSettings | None = None) -> None:
        self.plan = plan
        self.settings = settings or FeedforwardSettings()
        self.reference = Reference(plan)

    @property
    def rate_hz(self) -> float:
        """[Hz] how often the command is recomputed, ``settings.rate_hz``."""
        return self.settings.rate_hz

    def set_plan(self, plan: Plan) -> None:
        """Follow ``plan`` from the next step on (a replan, on the same plan clock)."""
        self.plan = plan
        self.reference = Reference(plan)

    def step(self, t: float, pose: Sequence[float]) -> tuple[tuple[float, ...], TrackerInfo]:
        t0 = time.perf_counter()
        s = self.settings
        r = self.reference.at(t)
        x, y, th = (float(v) for v in pose)
        c, sn = math.cos(th), math.sin(th)
        dxw, dyw = r.x - x, r.y - y
        ex, ey = c * dxw + sn * dyw, -sn * dxw + c * dyw  # error in the robot frame
        eth = _wrap(r.theta - th)
        om_lim, v_lim = s.max_turn_rate, s.max_speed
        if self.plan.drive == "unicycle":
            v = r.forward * math.cos(eth) + s.k_x * ex
            omega = (
                r.omega
                + r.forward * s.k_y * ey
                + (abs(r.forward) + 0.3) * s.k_theta * math.sin(eth)
            )
            u: tuple[float, ...] = (
                float(np.clip(v, -v_lim, v_lim)),
                float(np.clip(omega, -om_lim, om_lim)),
            )
        else:
            # reference body velocity, turned from the reference's frame into the robot's
            a = r.theta - th
            vx = math.cos(a) * r.forward - math.sin(a) * r.lateral + s.k_x * ex
            vy = math.sin(a) * r.forward + math.cos(a) * r.lateral + s.k_x * ey
            speed = math.hypot(vx, vy)
            if speed > v_lim:
                vx, vy = vx * v_lim / speed, vy * v_lim / speed
            omega = float(np.clip(r.omega + s.k_theta * eth, -om_lim, om_lim))
            u = (vx, vy, omega)
        elapsed = time.perf_counter() - t0
        info = TrackerInfo(
            solve_time_s=elapsed,
            step_time_s=elapsed,
            success=True,  # a closed-form law cannot fail
            status="closed form",
            iterations=0,
            tracking_error_m=math.hypot(dxw, dyw),
            heading_error_rad=_wrap(th - r.theta),  # measured - plan, as the NMPC reports it
            failures=0,
        )
        return u, info
