"""
core/integrate.py: the RK4 scheme of each form, for any number of components.

What a mutation run found no test pinned (docs/MUTATION.md lists the mutants each test
kills): the other tests run the general form only on autonomous dynamics, or against
itself, and never call a form without ``substeps``.
"""

import numpy as np
import pytest
from twolink_ros.core.integrate import rk4, rk4_any, rk4_four


def _cubic(t, x, u, params):
    """dx/dt = p (3 t^2 + u) for each component's p: exact for RK4 (degree <= 4 in t)."""
    return tuple(p * (3.0 * t ** 2 + u) for p in params)


@pytest.mark.parametrize('weights', [(1.0,), (2.0, -1.0, 0.5), (1.0, 2.0, 0.5, -1.0, 3.0)],
                         ids=['one', 'three', 'five'])
def test_rk4_is_exact_on_a_cubic_in_time_for_any_number_of_components(weights):
    """From t = 1 over 0.7 s in 3 substeps: each stage is taken at its own time."""
    x0 = tuple(float(i) for i in range(len(weights)))
    x = rk4(_cubic, 1.0, x0, 0.5, 0.7, substeps=3, params=weights)
    exact = (1.7 ** 3 - 1.0) + 0.5 * 0.7
    assert x == pytest.approx(tuple(x + p * exact for x, p in zip(x0, weights)), abs=1e-13)


def test_rk4_on_arrays_is_exact_on_a_cubic_in_time():
    """(q, dq) as two arrays of three joints, from t = 1 over 0.7 s in 3 substeps."""
    weights = (np.array([1.0, -2.0, 0.5]), np.array([3.0, 0.0, -1.0]))
    q, v = rk4(_cubic, 1.0, (np.zeros(3), np.ones(3)), 0.5, 0.7, substeps=3, params=weights)
    exact = (1.7 ** 3 - 1.0) + 0.5 * 0.7
    np.testing.assert_allclose(q, weights[0] * exact, rtol=0, atol=1e-13)
    np.testing.assert_allclose(v, 1.0 + weights[1] * exact, rtol=0, atol=1e-13)


@pytest.mark.parametrize('form', [rk4, rk4_any, rk4_four])
def test_one_step_without_substeps_is_the_taylor_polynomial_of_degree_four(form):
    """dx/dt = x over h: one RK4 step gives 1 + h + h^2/2 + h^3/6 + h^4/24 times x."""
    h = 0.1
    x = form(lambda t, x, u, params: x, 0.0, (1.0, 2.0, -1.0, 0.5), None, h)
    growth = 1.0 + h + h ** 2 / 2.0 + h ** 3 / 6.0 + h ** 4 / 24.0
    assert x == pytest.approx((growth, 2.0 * growth, -growth, 0.5 * growth), rel=1e-15)
