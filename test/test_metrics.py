"""
core.metrics on a small run worked out by hand (the mutation run's metrics.py survivors).

Five samples from t = 1 s (a window that does not start at 0), two joints: joint 1
converges at t = 2 s, joint 2 never does; the torques, the estimate's error and the
amplitudes are chosen so that every figure has one value a slip would change.
"""

from dataclasses import FrozenInstanceError
import math

import numpy as np
import pytest
from twolink_ros.core.metrics import compute_metrics, convergence_time, tracking_threshold
from twolink_ros.core.references import QuinticReference

T = [1.0, 1.5, 2.0, 2.5, 3.0]
E1 = [[0.1, 0.3], [-0.02, 0.2], [0.004, 0.1], [-0.001, 0.05], [0.002, 0.01]]
TAU = [[1.0, 0.0], [3.0, 0.0], [2.0, 0.0], [2.0, 0.0], [-1.0, 0.5]]
PHI_HAT = np.full((5, 2), 0.5)
# phi - phi_hat per sample; the MSE over joints: 1, 2, 0.25, 5, 0.5
ERROR = np.array([[1.0, 1.0], [0.0, 2.0], [0.5, 0.5], [3.0, 1.0], [1.0, 0.0]])
PHI = PHI_HAT + ERROR


def metrics(**kwargs):
    return compute_metrics(T, E1, TAU, PHI, PHI_HAT, amplitude=(0.5, 0.25), **kwargs)


def test_joint_figures_by_hand():
    first, second = metrics().joints
    assert first.max_abs_error == 0.1 and second.max_abs_error == 0.3
    assert first.rms_error == pytest.approx(math.sqrt((0.01 + 4e-4 + 1.6e-5 + 1e-6 + 4e-6) / 5))
    assert first.max_error_percent == pytest.approx(20.0)   # 100 * 0.1 / 0.5
    assert second.max_error_percent == pytest.approx(120.0)  # 100 * 0.3 / 0.25
    # |e| >= 0.005 last at t = 1.5: converged from the next sample on.
    assert first.convergence_time == 2.0
    assert first.max_error_after_convergence == 0.004  # the sample at tc counts
    assert second.convergence_time == math.inf
    assert math.isnan(second.max_error_after_convergence)
    assert first.peak_torque == 3.0 and second.peak_torque == 0.5
    # sum |d tau| over the window's span, 3 s - 1 s
    assert first.torque_variation == 3.0 and second.torque_variation == 0.25


def test_phi_hat_mse_min_max_and_final():
    run = metrics()
    assert (run.phi_hat_mse_min, run.phi_hat_mse_max, run.phi_hat_mse_final) == (0.25, 5.0, 0.5)


def test_window_selects_samples_inclusive():
    run = metrics(window=(1.5, 2.5))
    first, second = run.joints
    assert first.max_abs_error == 0.02 and second.max_abs_error == 0.2
    assert first.torque_variation == 1.0  # |2 - 3| + |2 - 2| over 1 s
    assert (run.phi_hat_mse_min, run.phi_hat_mse_max, run.phi_hat_mse_final) == (0.25, 5.0, 5.0)


def test_as_dict_by_joint_name():
    run = metrics()
    out = run.as_dict(('shoulder', 'elbow'))
    assert list(out) == ['shoulder', 'elbow', 'phi_hat_mse']
    assert out['shoulder']['convergence_time'] == 2.0 and out['elbow']['peak_torque'] == 0.5
    assert out['phi_hat_mse'] == {'min': 0.25, 'max': 5.0, 'final': 0.5}
    assert list(run.as_dict()) == ['joint1', 'joint2', 'phi_hat_mse']


def test_an_error_at_exactly_the_tolerance_is_not_converged():
    assert convergence_time([0.0, 1.0, 2.0], [0.005, 0.001, 0.0], 0.005) == 1.0
    assert convergence_time([0.0, 1.0], [0.001, 0.0], 0.005) == 0.0


def test_metrics_are_frozen():
    run = metrics()
    with pytest.raises(FrozenInstanceError):
        run.phi_hat_mse_min = 0.0
    with pytest.raises(FrozenInstanceError):
        run.joints[0].peak_torque = 0.0


def test_a_reference_that_does_not_move_has_no_tracking_threshold():
    """The reason, which ``twolink sweep`` shows after ``--threshold:``, is one line."""
    still = QuinticReference(start=(0.3, 0.3), goal=(0.3, 0.3))
    with pytest.raises(ValueError, match=r'^the reference does not move: no tracking '
                                         r'threshold follows from it$'):
        tracking_threshold(still)
