"""The plan's reference: the many-times sampler gives the one-point sampler's numbers, to the
last bit."""

from __future__ import annotations

from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import pytest

from doorway import plan
from doorway.reference import Reference
from doorway.scene import load_scene

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize("name", ["push-left.toml", "pull-omni.toml"])  # unicycle, omni
def test_many_times_at_once_are_the_one_point_samples(name):
    p = plan(load_scene(EXAMPLES / name))
    ref = Reference(p)
    rng = np.random.default_rng(3)
    t = np.concatenate([
        [p.t[0] - 1.0, p.t[0], p.t[-1], p.t[-1] + 1.0],  # at rest before and after
        p.t,  # on the knots
        0.5 * (p.t[1:] + p.t[:-1]),
        rng.uniform(p.t[0] - 0.3, p.t[-1] + 0.3, 300),
    ])  # fmt: skip
    many = ref.at_times(t)
    for i, ti in enumerate(t):
        one, row = ref.at(float(ti)), many.point(i)
        for f in fields(one):
            assert getattr(row, f.name) == getattr(one, f.name), f"{f.name} at t = {ti}"
    assert not np.any(many.forward[:4]) and not np.any(many.omega[:4])  # at rest out of its times
    if name == "pull-omni.toml":
        assert np.any(many.lateral != 0.0)
    mid = float(0.5 * (p.t[3] + p.t[4]))
    assert ref.at_times(mid).point(0) == ref.at(mid)  # one time, as a one-element sample


def test_a_one_knot_plan_is_at_rest_on_its_knot():
    p = plan(load_scene(EXAMPLES / "push-left.toml"))
    one = replace(
        p, t=p.t[:1], x=p.x[:1], y=p.y[:1], theta_base=p.theta_base[:1],
        theta_door=p.theta_door[:1], controls={k: v[:0] for k, v in p.controls.items()},
    )  # fmt: skip
    many = Reference(one).at_times([-1.0, 0.0, 2.0])
    np.testing.assert_array_equal(many.x, [p.x[0]] * 3)
    np.testing.assert_array_equal(many.door, [p.theta_door[0]] * 3)
    assert not np.any(many.forward) and not np.any(many.omega_door)
