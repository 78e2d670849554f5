"""The one integrator: classic fourth-order Runge-Kutta on ``f(t, x, u) -> dx/dt``."""

from typing import Callable

import numpy as np

Dynamics = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


def rk4(f: Dynamics, t: float, x: np.ndarray, u: np.ndarray, dt: float,
        substeps: int = 1) -> np.ndarray:
    """
    Advance ``x`` from ``t`` to ``t + dt`` with ``substeps`` RK4 steps, ``u`` held.

    ``u`` is held constant over the interval (zero-order hold), as a sampled command is.
    """
    h = dt / substeps
    for i in range(substeps):
        ti = t + i * h
        k1 = f(ti, x, u)
        k2 = f(ti + 0.5 * h, x + 0.5 * h * k1, u)
        k3 = f(ti + 0.5 * h, x + 0.5 * h * k2, u)
        k4 = f(ti + h, x + h * k3, u)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x
