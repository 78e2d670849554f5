"""Offline closed loop: the same objects the nodes run, stepped in one process.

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
    """Run ``scenario`` (optionally with another controller kind) and return its series.

    ``progress(k, n)`` is called every 1000 steps for long runs.
    """
    ctrl_cfg = scenario.controller if controller is None else replace(
        scenario.controller, kind=controller)
    ctrl = make_controller(ctrl_cfg)
    plant = PlantSimulator(scenario.plant)
    period_ns = scenario.plant.period_ns
    n = scenario.steps + 1
    rec = {name: np.zeros((n, 2)) for name in SimResult.FIELDS}
    t = np.zeros(n)
    for k in range(n):
        tk = stamp_ns(k, period_ns) * 1e-9
        q, v = plant.q, plant.v
        ref = scenario.reference.sample(tk)
        tau_d, tip_force = scenario.disturbance.sample(tk)
        out = ctrl.update(tk, q, v, ref)
        t[k] = tk
        row = dict(q=q, v=v, q_d=ref.q, v_d=ref.v, a_d=ref.a, tau=out.tau, tau_d=tau_d,
                   tip_force=tip_force, phi=plant.lumped_disturbance(q, v, tau_d, tip_force),
                   phi_hat=out.phi_hat, e1=out.e1, e2=out.e2, s=out.s,
                   tip=plant.model.tip_position(q), tip_d=plant.model.tip_position(ref.q))
        for name, value in row.items():
            rec[name][k] = value
        if k + 1 < n:
            dt = (stamp_ns(k + 1, period_ns) - stamp_ns(k, period_ns)) * 1e-9
            plant.step(tk, dt, out.tau, tau_d, tip_force)
        if progress is not None and k % 1000 == 0:
            progress(k, n)
    return SimResult(t=t, controller=ctrl_cfg.kind, **rec)
