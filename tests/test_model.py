"""Model properties: Jacobians against finite differences, exact vs Euler steps, symmetry."""

import casadi as ca
import numpy as np
import pytest

from doorway.planning.model import CoupledModel
from doorway.planning.terms.equations import (
    handle_distance_sq,
    manipulation_penalty,
    segment_distance_sq,
)
from doorway.scene import load_scene

EXAMPLES = __import__("pathlib").Path(__file__).resolve().parents[1] / "examples"


def central_jacobian(fun, z, h=1e-6):
    z = np.asarray(z, dtype=float)
    cols = []
    for i in range(len(z)):
        e = np.zeros_like(z)
        e[i] = h
        cols.append((fun(z + e) - fun(z - e)) / (2 * h))
    return np.column_stack(cols)


@pytest.mark.parametrize("drive", ["unicycle", "omni"])
@pytest.mark.parametrize("method", ["euler", "exact"])
def test_step_jacobian_matches_finite_differences(drive, method):
    model = CoupledModel(drive)
    F = model.step_function(method)
    x, u, dt = ca.SX.sym("x", 4), ca.SX.sym("u", model.nu), ca.SX.sym("dt")
    z = ca.vertcat(x, u, dt)
    J = ca.Function("J", [z], [ca.jacobian(F(x, u, dt), z)])
    rng = np.random.default_rng(0)
    for omega in (0.0, 1e-5, 0.7, -1.3):  # include the sinc switch near zero turn rate
        z0 = np.concatenate([rng.normal(size=4), rng.normal(size=model.nu), [0.2]])
        z0[4 + model.nu - 2] = omega

        def fun(zz):
            return np.asarray(F(zz[:4], zz[4 : 4 + model.nu], zz[-1])).ravel()

        np.testing.assert_allclose(np.asarray(J(z0)), central_jacobian(fun, z0), atol=1e-6)


@pytest.mark.parametrize("drive", ["unicycle", "omni"])
def test_exact_step_agrees_with_fine_euler_integration(drive):
    model = CoupledModel(drive)
    exact, euler = model.step_function("exact"), model.step_function("euler")
    rng = np.random.default_rng(1)
    for _ in range(5):
        x0 = rng.normal(size=4)
        u = rng.normal(size=model.nu)
        xe = np.asarray(exact(x0, u, 0.4)).ravel()
        xf = x0.copy()
        for _ in range(4000):
            xf = np.asarray(euler(xf, u, 0.4 / 4000)).ravel()
        np.testing.assert_allclose(xe, xf, atol=1e-4)


def test_unicycle_exact_step_has_no_side_slip():
    model = CoupledModel("unicycle")
    F = model.step_function("exact")
    x0 = np.array([0.3, -0.2, 0.4, 0.0])
    x1 = np.asarray(F(x0, [0.5, 1.0, 0.0], 0.3)).ravel()
    mean_heading = 0.5 * (x0[2] + x1[2])
    chord = x1[:2] - x0[:2]
    lateral = -np.sin(mean_heading) * chord[0] + np.cos(mean_heading) * chord[1]
    assert abs(lateral) < 1e-12


def test_reach_and_clearance_gradients_match_finite_differences():
    door = load_scene(EXAMPLES / "push-left.toml").door
    z = ca.SX.sym("z", 4)  # x, y, theta_door, omega_door
    d_sq = handle_distance_sq(z[:2], z[2], door)
    terms = ca.vertcat(
        d_sq, segment_distance_sq(z[:2], ca.DM(door.hinge), ca.DM(door.free_edge(0.0)))
    )
    J = ca.Function("J", [z], [ca.jacobian(terms, z)])
    f = ca.Function("f", [z], [terms])
    for z0 in ([-0.6, 0.1, 1.2, 0.3], [0.4, -0.9, 0.5, -0.2], [1.5, -0.2, 0.1, 0.0]):
        np.testing.assert_allclose(
            np.asarray(J(z0)), central_jacobian(lambda zz: np.asarray(f(zz)).ravel(), z0), atol=1e-6
        )


def test_manipulation_penalty_is_zero_inside_reach_and_scales_with_door_rate():
    d_sq, w = ca.SX.sym("d"), ca.SX.sym("w")
    f = ca.Function("f", [d_sq, w], [manipulation_penalty(d_sq, w, 0.35, 0.9)])
    assert float(f(0.6**2, 0.5)) == 0.0
    assert float(f(1.0, 0.0)) == 0.0
    assert np.isclose(float(f(1.0, -0.5)), (1.0 - 0.81) * 0.5)
    assert np.isclose(float(f(0.2**2, 0.5)), (0.35**2 - 0.04) * 0.5)
