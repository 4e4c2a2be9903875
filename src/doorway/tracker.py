"""What the simulator needs from a base tracker: the :class:`Tracker` protocol and its info record.

Two trackers satisfy it: the NMPC :class:`doorway.base_tracker.BaseTracker` (needs CasADi) and
the closed-form :class:`doorway.feedforward_tracker.FeedforwardTracker`. Both return the same
:class:`TrackerInfo` from every :meth:`Tracker.step`. This module imports neither, so the
simulator can name the protocol without the NMPC installed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, runtime_checkable

if TYPE_CHECKING:
    from .plan import Plan


@dataclass(frozen=True)
class TrackerInfo:
    """What one :meth:`Tracker.step` did."""

    solve_time_s: float  # [s] wall time of the solver call(s) in this tick
    step_time_s: float  # [s] wall time of the whole step() (reference, warm start, solve)
    success: bool  # the command is the tracker's own; False: a fallback input
    status: str  # the backend's return status ("closed form" for the feedforward law)
    iterations: int  # [-] NLP iterations (or QPs for the RTI); 0 for a closed-form law
    tracking_error_m: float  # [m] |measured position - plan position at t|
    heading_error_rad: float  # [rad] measured heading - plan heading at t, wrapped to [-pi, pi)
    failures: int  # [-] ticks without success so far, this one included


@runtime_checkable
class Tracker(Protocol):
    """A base tracker: the base command for the measured pose at plan time ``t``.

    ``step`` is called every ``1 / rate_hz`` seconds of plan time (not while the plan clock
    stands still); its command is held in between. The command is ``(v, omega)`` for a unicycle
    plan, body-frame ``(vx, vy, omega)`` for an omni plan.
    """

    @property
    def name(self) -> str:
        """Short name reported in the metrics ("mpc", "feedforward")."""
        ...

    @property
    def rate_hz(self) -> float:
        """[Hz] how often :meth:`step` wants to be called."""
        ...

    def step(self, t: float, pose: Sequence[float]) -> tuple[Sequence[float], TrackerInfo]:
        """Command for the measured ``pose`` (x [m], y [m], theta [rad]) at plan time ``t``."""
        ...

    def set_plan(self, plan: Plan) -> None:
        """Follow ``plan`` from the next step on (a replan, on the same plan clock)."""
        ...
