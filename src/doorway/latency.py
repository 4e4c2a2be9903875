"""The command latency, estimated online: which delay of the commands sent best explains the
base's motion that the wheel encoders measured.

A robot whose drive commands take ``L`` control periods to reach the wheels moves, during
period ``k``, as it was told to in period ``k - L``. :class:`LatencyEstimator` keeps the last
``window`` body-frame velocities the encoders measured and the commands sent, and each period
scores every delay ``L`` in ``0 .. max_periods`` by the squared error of the measured velocities
against the commands ``L`` periods older (yaw rate weighted by ``yaw_weight``). The estimate
moves to the best delay only when the commands varied enough over the window to tell delays
apart (``min_excitation``: a base that stands or cruises at one speed fits every delay) and
the best delay explains the motion with at most ``switch_ratio`` of the present estimate's
error; so it does not flicker on noise. The velocity servos' own lag (about 9 ms for the Husky
against a 40 ms period) shifts each period's mean velocity by a fraction of a period, so a
robot without delay is estimated at 0.

The executor (:mod:`doorway.simulation`) hands the estimate to the same Smith predictor a
known latency uses (``SimSettings.latency``): the tracker and the IK aim at where the commands
on their way will have taken the base.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .exceptions import DoorwayError


@dataclass(frozen=True)
class LatencySettings:
    """How the command latency is estimated online (:class:`LatencyEstimator`)."""

    max_periods: int = 10  # [control periods] the largest latency considered
    window: int = 50  # [control periods] measurements compared (2 s at 25 Hz)
    yaw_weight: float = 0.5  # [m/rad] weight of a yaw rate's error against a speed's
    min_excitation: float = 0.005  # [(m/s)^2] least sum, over the window, of the squared
    # changes of the command from one period to the next (yaw weighted): below it the
    # commands are too steady to tell one delay from another
    switch_ratio: float = 0.5  # [-] the estimate moves to another delay whose squared error
    # is at most this fraction of the present estimate's


class LatencyEstimator:
    """The command latency [control periods] that best explains the measured base motion."""

    def __init__(self, settings: LatencySettings | None = None, prior: int = 0) -> None:
        self.settings = s = settings or LatencySettings()
        for name, value, ok, want in (
            ("max_periods", s.max_periods, s.max_periods >= 0, ">= 0 control periods"),
            ("window", s.window, s.window >= 2, ">= 2 control periods"),
            ("yaw_weight", s.yaw_weight, s.yaw_weight >= 0.0, ">= 0 m/rad"),
            ("min_excitation", s.min_excitation, s.min_excitation >= 0.0, ">= 0 (m/s)^2"),
            ("switch_ratio", s.switch_ratio, 0.0 < s.switch_ratio <= 1.0, "in (0, 1]"),
        ):
            if not ok:
                raise DoorwayError(
                    f"LatencySettings.{name} = {value}: give a value {want} "
                    f"(default {getattr(LatencySettings(), name)})"
                )
        self.latency = int(np.clip(prior, 0, s.max_periods))  # [control periods] the estimate
        self.changes: list[tuple[int, int]] = []  # (period, new estimate) each time it moved
        self._period = 0
        self._weights = np.array([1.0, 1.0, s.yaw_weight])
        # the commands sent, oldest first (zeros before the first; the last, this period's, is
        # in no measurement yet), and the measurements
        self._commands = np.zeros((s.max_periods + s.window + 1, 3))
        self._measured = np.zeros((s.window, 3))
        self._count = 0  # measurements received

    def update(self, measured: np.ndarray, command: np.ndarray) -> int:
        """One control period: ``measured``, the body-frame velocity (forward, lateral [m/s],
        yaw [rad/s]) the encoders saw over the period just ended, and ``command``, the one
        sent in this period (same units). Returns the estimate [control periods].

        The measurement belongs to the command sent one period before this one: with no delay
        the base moved in the period just ended as the previous command said."""
        _push(self._measured, np.asarray(measured, dtype=float) * self._weights)
        _push(self._commands, np.asarray(command, dtype=float) * self._weights)
        self._count += 1
        if self._count >= self.settings.window:
            self._score()
        self._period += 1
        return self.latency

    def errors(self) -> np.ndarray:
        """The squared error [(m/s)^2] of the window's measurements against the commands sent
        ``lag`` periods before them, for lag 0 .. max_periods."""
        s = self.settings
        # window i holds the commands i .. i + window - 1: lag max_periods - i
        before = self._commands[:-1]  # the commands the measurements can show
        shifted = np.lib.stride_tricks.sliding_window_view(before, s.window, axis=0)
        miss = shifted - self._measured.T[None]  # (max_periods + 1, 3, window)
        return np.einsum("ijk,ijk->i", miss, miss)[::-1]

    def _score(self) -> None:
        s = self.settings
        steps = np.diff(self._commands[-s.window - 2 : -1], axis=0)
        if float(np.einsum("ij,ij->", steps, steps)) < s.min_excitation:
            return
        errors = self.errors()
        best = int(np.argmin(errors))
        if best != self.latency and errors[best] <= s.switch_ratio * errors[self.latency]:
            self.latency = best
            self.changes.append((self._period, best))


def _push(buffer: np.ndarray, row: np.ndarray) -> None:
    """Shift ``buffer``'s rows one up and put ``row`` last (the newest)."""
    buffer[:-1] = buffer[1:]
    buffer[-1] = row
