"""
Offline closed loop: the same objects the nodes run, stepped in one process.

Step k at t_k = k * period (integer nanoseconds, as the graph stamps it):
reference and disturbance are sampled at t_k, the controller computes tau_k from the
state at t_k, and the plant integrates to t_{k+1} holding tau_k and the disturbance.
The node graph in lockstep performs exactly these operations in this order.
"""

from dataclasses import dataclass, replace
from typing import Callable, Optional

import numpy as np

from twolink_ros.core.config import Scenario
from twolink_ros.core.controllers import make_controller
from twolink_ros.core.plant import PlantSimulator


@dataclass
class SimResult:
    """Time series of a run; arrays have shape (N,) for ``t`` and (N, 2) otherwise."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    q_d: np.ndarray
    v_d: np.ndarray
    a_d: np.ndarray
    tau: np.ndarray
    tau_d: np.ndarray
    tip_force: np.ndarray
    phi: np.ndarray
    phi_hat: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    s: np.ndarray
    tip: np.ndarray
    tip_d: np.ndarray
    controller: str = 'absmc'

    FIELDS = ('q', 'v', 'q_d', 'v_d', 'a_d', 'tau', 'tau_d', 'tip_force', 'phi', 'phi_hat',
              'e1', 'e2', 's', 'tip', 'tip_d')


def stamp_ns(k: int, period_ns: int) -> int:
    """Stamp of step k in integer nanoseconds."""
    return k * period_ns


def simulate(scenario: Scenario, controller: Optional[str] = None,
             progress: Optional[Callable[[int, int], None]] = None) -> SimResult:
    """
    Run ``scenario`` (optionally with another controller kind) and return its series.

    ``progress(k, n)`` is called every 1000 steps for long runs.
    The derived series ``phi``, ``tip`` and ``tip_d`` are functions of the recorded
    step-k values only, so they are evaluated over the whole run at the end; they equal
    ``plant.lumped_disturbance`` and ``model.tip_position`` of step k to round-off.
    """
    ctrl_cfg = scenario.controller if controller is None else replace(
        scenario.controller, kind=controller)
    ctrl = make_controller(ctrl_cfg)
    plant = PlantSimulator(scenario.plant)
    period_ns = scenario.plant.period_ns
    n = scenario.steps + 1
    rows = {name: [None] * n for name in _STEP_FIELDS}
    rq, rv, rqd, rvd, rad, rtau, rtd, rtip, rph, re1, re2, rs = (
        rows[name] for name in _STEP_FIELDS)
    t = np.zeros(n)
    sample_ref, sample_dist = scenario.reference.sample, scenario.disturbance.sample
    for k in range(n):
        tk = stamp_ns(k, period_ns) * 1e-9
        q, v = plant.q, plant.v
        ref = sample_ref(tk)
        tau_d, tip_force = sample_dist(tk)
        out = ctrl.update(tk, q, v, ref)
        t[k] = tk
        rq[k], rv[k], rqd[k], rvd[k], rad[k] = q, v, ref.q, ref.v, ref.a
        rtau[k], rtd[k], rtip[k] = out.tau, tau_d, tip_force
        rph[k], re1[k], re2[k], rs[k] = out.phi_hat, out.e1, out.e2, out.s
        if k + 1 < n:
            dt = (stamp_ns(k + 1, period_ns) - stamp_ns(k, period_ns)) * 1e-9
            plant.step(tk, dt, out.tau, tau_d, tip_force)
        if progress is not None and k % 1000 == 0:
            progress(k, n)
    rec = {name: _stack(rows[name]) for name in _STEP_FIELDS}
    rec['phi'] = plant._lumped_disturbance_series(rec['q'], rec['v'], rec['tau_d'],
                                                  rec['tip_force'])
    rec['tip'] = plant.model.tip_position(rec['q'].T).T.reshape(n, 2)
    rec['tip_d'] = plant.model.tip_position(rec['q_d'].T).T.reshape(n, 2)
    return SimResult(t=t, controller=ctrl_cfg.kind, **rec)


# Series recorded at each step; the rest of SimResult.FIELDS is derived from them.
_STEP_FIELDS = ('q', 'v', 'q_d', 'v_d', 'a_d', 'tau', 'tau_d', 'tip_force', 'phi_hat',
                'e1', 'e2', 's')


def _stack(rows) -> np.ndarray:
    """List of n values of shape (2,) -> float array (n, 2)."""
    return np.array(rows, dtype=float).reshape(len(rows), 2)
