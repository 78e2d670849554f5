"""
What a controller sends when it cannot compute a command it trusts, and input checks.

Used by the controller node's watchdog (stale joint states or reference) and after a
rejected input; kept here so it is tested without a graph.
"""

from dataclasses import dataclass
from typing import Optional

import numpy as np

from twolink_ros.core.errors import InputError
from twolink_ros.core.model import TwoLinkModel
from twolink_ros.core.validate import choice, non_negative, positive

SAFE_MODES = ('zero', 'gravity', 'damping')

# Largest |value| accepted in a joint state or reference [rad, rad/s, rad/s^2]: beyond
# any joint, and far enough from overflow that the law's products (C(q, dq) dq ~ dq^2,
# gains times errors, B^-1 s) stay finite, so no finite input makes a NaN torque or a
# NaN estimate (1.7e308 did: phi_hat became NaN for good).
MAX_INPUT_MAGNITUDE = 1e6


@dataclass(frozen=True)
class SafetyConfig:
    """
    Watchdog timeouts [s], the safe command, and input plausibility bounds.

    ``safe_mode``: 'zero' torque (default); 'gravity' holds g(q) of the last state
    (for an arm whose driver does not compensate gravity); 'damping' adds
    -``safe_damping`` dq to that (the controller passes dq = 0 while joint_states is
    stale: a stale velocity held as a torque would drive the arm, not brake it).
    ``max_reference_jump`` [rad] bounds the change of the reference between consecutive
    messages; ``max_future_stamp`` [s] bounds how far ahead of the controller's clock a
    stamp may be.
    """

    state_timeout: float = 0.02
    reference_timeout: float = 0.1
    safe_mode: str = 'zero'
    safe_damping: float = 0.5
    max_reference_jump: float = 0.2
    max_future_stamp: float = 0.5

    def __post_init__(self):
        for name in ('state_timeout', 'reference_timeout', 'max_reference_jump',
                     'max_future_stamp'):
            positive(name, getattr(self, name))
        non_negative('safe_damping', self.safe_damping)
        choice('safe_mode', self.safe_mode, SAFE_MODES)


def safe_torque(config: SafetyConfig, model: TwoLinkModel, q: Optional[np.ndarray],
                v: Optional[np.ndarray], torque_limit: np.ndarray,
                gravity_compensation: bool = True) -> np.ndarray:
    """
    Return the safe command [N m], (2,), always finite and within ``torque_limit``.

    Without a trusted last state (q or v None) it is zero torque whatever the mode.
    """
    tau = np.zeros(2)
    if config.safe_mode != 'zero' and q is not None and v is not None:
        if gravity_compensation:
            tau = tau + model.gravity(q)
        if config.safe_mode == 'damping':
            tau = tau - config.safe_damping * v
    if not np.all(np.isfinite(tau)):
        tau = np.zeros(2)
    return np.clip(tau, -torque_limit, torque_limit)


def check_reference_jump(previous: Optional[np.ndarray], q_d: np.ndarray,
                         bound: float) -> None:
    """
    Raise InputError if the reference moves more than ``bound`` rad at once.

    ``q_d`` is one point (n,) or a window of consecutive points (P, n); the first is
    compared with ``previous`` (the last accepted point, if any), each later one with
    the point before it.
    """
    q_d = np.atleast_2d(np.asarray(q_d, dtype=float))
    if len(q_d) == 1:  # one point: on floats (numpy's per-call cost is most of it)
        if previous is None:
            return
        jumps = [abs(a - b) for a, b in zip(q_d[0].tolist(), np.asarray(previous).tolist())]
    else:
        if previous is not None:
            q_d = np.vstack([previous, q_d])
        jumps = np.abs(np.diff(q_d, axis=0)).ravel().tolist()
    if all(j <= bound for j in jumps):  # NaN is a jump too
        return
    jump = float(np.max(jumps))  # NaN if any is NaN
    raise InputError(f'reference jumps by {jump:.3g} rad (> max_reference_jump {bound:g})')


def check_magnitude(what: str, x: np.ndarray, bound: float = MAX_INPUT_MAGNITUDE) -> None:
    """Raise InputError unless every |x| <= ``bound`` (NaN and inf fail too)."""
    x = np.asarray(x, dtype=float)
    # A joint vector is checked on floats (numpy's per-call cost is most of it).
    within = (all(-bound <= v <= bound for v in x.ravel().tolist()) if x.size <= 8
              else bool(np.all(np.abs(x) <= bound)))
    if not within:
        raise InputError(f'{what}: value beyond +-{bound:g} {x.tolist()}')
