"""The guess's share of the horizon among approach, opening and exit (guess._phase_counts)."""

import math

import numpy as np
import pytest

from doorway.exceptions import PlanningError
from doorway.planning.formulation import REACH_TIME
from doorway.planning.guess import DOOR_PHASE_SLACK, _phase_counts


@pytest.mark.parametrize("seed", range(20))
def test_the_phases_share_the_horizon_and_keep_their_least_times(seed):
    rng = np.random.default_rng(seed)
    n, step = int(rng.integers(60, 160)), float(rng.uniform(0.15, 0.35))
    n_hold = int(rng.integers(0, 12))
    door_time = float(rng.uniform(1.5, 4.0))  # [s] the swing at the door's rate limit
    times = rng.uniform(0.1, 12.0, 3)  # [s] approach, opening, exit at the guess's speeds
    counts = _phase_counts(times, n, step, n_hold, door_time)
    assert counts.sum() == n - n_hold
    assert np.all(counts >= 4)
    assert counts[0] * step >= REACH_TIME - 1e-9  # the arm reaches before the door moves
    least = math.ceil(DOOR_PHASE_SLACK * door_time / step)
    assert counts[1] >= min(least, counts[1] + counts[0] + counts[2] - 8)


def test_a_near_start_gets_the_reach_time_from_the_exit():
    # the approach's own time (0.5 s) is far below the arm's 3 s: the knots come from the exit
    counts = _phase_counts(np.array([0.5, 6.0, 12.0]), 100, 0.25, 10, 3.0)
    assert counts[0] == math.ceil(REACH_TIME / 0.25)
    assert counts.sum() == 90


def test_a_horizon_without_room_for_the_reach_is_refused_naming_the_duration():
    with pytest.raises(PlanningError, match=r"\[planner\] duration"):
        _phase_counts(np.array([0.1, 10.0, 0.1]), 20, 0.5, 0, 8.0)
