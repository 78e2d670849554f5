"""
What a controller sends when it cannot compute a command it trusts, and input checks.

Used by the controller node's watchdog (stale joint states or reference), after a
rejected input, for the plausibility of joint states (``StateGate``), and for every
command of the law (realtime re-acquisition and rate bound: ``ReferenceGate``,
``CommandRamp``); kept here so it is tested without a graph.
"""

from dataclasses import dataclass, fields
from typing import Optional, Sequence

import numpy as np

from twolink_ros.core.errors import InputError
from twolink_ros.core.model import TwoLinkModel
from twolink_ros.core.validate import bounded, check_fields

SAFE_MODES = ('zero', 'gravity', 'damping')

# Largest |value| accepted in a joint state or reference [rad, rad/s, rad/s^2]: beyond
# any joint, and far enough from overflow that the law's products (C(q, dq) dq ~ dq^2,
# gains times errors, B^-1 s) stay finite, so no finite input makes a NaN torque or a
# NaN estimate (1.7e308 did: phi_hat became NaN for good).
MAX_INPUT_MAGNITUDE = 1e6

# A joint state's position may move from the last accepted one by this factor times the
# larger of its two measured speeds and the elapsed stamp time, plus state_jump_margin:
# twice, for a velocity a driver filters (it lags an acceleration) and stamp jitter.
STATE_JUMP_VELOCITY_FACTOR = 2.0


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
    stamp may be, ``max_stamp_age`` [s] how far behind (realtime). Re-acquisition
    (realtime): a reference that does not continue the one tracked is taken once
    ``reacquire_samples`` messages in a row continue each other (``ReferenceGate``), a
    joint state that does not continue the last one (``state_jump_margin`` [rad],
    ``StateGate``) likewise, and every command of the law moves from the one last sent
    by at most ``max_torque_step`` [N m] per joint (``CommandRamp``). Every field's
    bounds (``bounded``) are the parameter's (core/params.py takes them from here).
    """

    # Each has an upper bound beyond which it would no longer protect, and why.
    state_timeout: float = bounded(
        0.02, minimum=0.0, exclusive=True, maximum=1.0,
        why='a silent joint_states stream is caught too late: an arm moving at 1 rad/s '
            'travels a radian on its last command')
    reference_timeout: float = bounded(
        0.1, minimum=0.0, exclusive=True, maximum=2.0,
        why='a reference that stopped is tracked for seconds as a setpoint held')
    safe_mode: str = bounded('zero', choices=SAFE_MODES)
    safe_damping: float = bounded(
        0.5, minimum=0.0, maximum=100.0,
        why='even slow motions (0.01 rad/s on a 1 N m limit) would command the torque '
            'limit: a sampled brake that strong rings')
    max_reference_jump: float = bounded(
        0.2, minimum=0.0, exclusive=True, maximum=1.0,
        why='a spike of a sixth of a turn would be tracked')
    max_future_stamp: float = bounded(
        0.5, minimum=0.0, exclusive=True, maximum=1.0,
        why='a stamp accepted that far ahead blocks every later sample until the clock '
            'reaches it')
    max_stamp_age: float = bounded(
        0.5, minimum=0.0, exclusive=True, maximum=1.0,
        why='an older sample describes an arm that has moved since (a radian at 1 rad/s)')
    # One message alone never makes a jump acceptable: at least itself and one more.
    reacquire_samples: int = bounded(
        5, minimum=2, maximum=100,
        why='an input that jumped would take more than 0.5 s at 200 Hz to be taken back')
    max_torque_step: float = bounded(
        0.2, minimum=0.0, exclusive=True, maximum=1.0,
        why='a larger change per command (1000 N m/s at 1 kHz) is a step, not a ramp')
    state_jump_margin: float = bounded(
        0.05, minimum=0.0, exclusive=True, maximum=0.5,
        why='a joint_states spike of 30 degrees would pass as a measurement')

    def __post_init__(self):
        check_fields(self)

    def changes(self, other: 'SafetyConfig') -> list:
        """Return ``'name old -> new'`` for every field that differs in ``other``."""
        return [f'{f.name} {getattr(self, f.name)!r} -> {getattr(other, f.name)!r}'
                for f in fields(self) if getattr(self, f.name) != getattr(other, f.name)]


def safe_torque(config: SafetyConfig, model: TwoLinkModel, q: Optional[np.ndarray],
                v: Optional[np.ndarray], torque_limit: np.ndarray,
                gravity_compensation: bool = True) -> np.ndarray:
    """
    Return the safe command [N m], (n,), always finite and within ``torque_limit``.

    ``model`` is the controller's (any with ``gravity(q)``, e.g. a ``UrdfModel``); n is
    the length of ``torque_limit``. Without a trusted last state (q or v None) it is zero
    torque whatever the mode.
    """
    tau = np.zeros(len(torque_limit))
    if config.safe_mode != 'zero' and q is not None and v is not None:
        if gravity_compensation:
            tau = tau + model.gravity(q)
        if config.safe_mode == 'damping':
            tau = tau - config.safe_damping * v
    if not np.all(np.isfinite(tau)):
        tau = np.zeros(len(torque_limit))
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


def check_magnitude(what: str, x, bound: float = MAX_INPUT_MAGNITUDE) -> None:
    """Raise InputError unless every |x| <= ``bound`` (NaN and inf fail too); x array or list."""
    # A joint vector is checked on floats (numpy's per-call cost is most of it).
    if type(x) is not list:
        x = np.asarray(x, dtype=float)
        x = x.ravel().tolist() if x.size <= 8 else x
    within = (all(-bound <= v <= bound for v in x) if type(x) is list
              else bool(np.all(np.abs(x) <= bound)))
    if not within:
        raise InputError(f'{what}: value beyond +-{bound:g} {np.asarray(x).tolist()}')


class ReferenceGate:
    """
    Which reference messages the controller takes (realtime re-acquisition policy).

    A message whose first point is within ``bound`` of the last accepted point continues
    the tracked reference and is taken at once ('continue'). Any other message -- the
    first ever, the first after a gap, a jump -- starts a candidate stream, or extends it
    when its first point is within ``bound`` of the candidate's last point; the candidate
    is taken when ``needed`` messages in a row did so ('reacquired'), and until then
    nothing of it is used ('pending'). While a reference is tracked, a message that
    starts a new candidate is a jump ('jump': the caller rejects it, ``error`` says why).
    So a single spike is rejected and forgotten, and a reference that restarts elsewhere
    or resumes after a gap is followed after ``needed`` messages, never compared for good
    with a point from before the jump. Each message's points must continue each other
    (``check_reference_jump``) before they are offered.
    """

    def __init__(self, needed: int, bound: float):
        self.needed = needed
        self.bound = bound
        self.last = None        # last point of the last accepted message
        self.tracking = False   # a reference is tracked (accepted, not lost since)
        self.candidate = None   # last point of the candidate stream
        self.count = 0          # its messages in a row
        self.error = None       # InputError of the last 'jump'

    def offer(self, first: Sequence[float], last: Sequence[float]) -> str:
        """Offer a message by its first and last point; return what to do with it."""
        if self.last is not None and self._within(self.last, first):
            self._accept(last)
            return 'continue'
        if self.candidate is not None and self._within(self.candidate, first):
            self.count += 1
        else:
            self.count = 1
        self.candidate = list(last)
        if self.count >= self.needed:
            self._accept(last)
            return 'reacquired'
        if self.tracking and self.count == 1:
            try:
                check_reference_jump(self.last, np.asarray(first, dtype=float), self.bound)
            except InputError as err:
                self.error = InputError(f'{err}: re-acquiring after {self.needed} '
                                        'consistent messages')
            return 'jump'
        return 'pending'

    def broken(self) -> None:
        """Forget the candidate: a rejected message breaks its row."""
        self.candidate, self.count = None, 0

    def lost(self) -> None:
        """Mark the tracked reference stale: what comes next is acquired, not a jump."""
        self.tracking = False

    def _accept(self, last) -> None:
        self.last = list(last)
        self.tracking = True
        self.candidate, self.count = None, 0

    def _within(self, a, b) -> bool:
        # NaN is never within (the points are checked finite before, still).
        return all(abs(x - y) <= self.bound for x, y in zip(a, b))


class StateGate:
    """
    Which joint states the realtime controller takes (plausibility, re-acquisition).

    A sample continues the last accepted one when every joint's position moved by at
    most ``STATE_JUMP_VELOCITY_FACTOR`` x max(|v| of the two samples) x the time between
    their stamps + ``margin`` [rad]: what its own velocities allow. Any other sample is
    a jump ('jump': rejected, ``error`` says why) and starts a candidate stream, or
    extends it when it continues the candidate's last sample by the same rule; the
    candidate is taken when ``needed`` samples in a row did so ('reacquired'). So a
    spike is rejected and forgotten, and positions that really moved elsewhere (an arm
    pushed while its stream was cut, a driver re-homed) are followed after ``needed``
    samples, with the command ramped (``CommandRamp``). The first sample ever is taken.
    ``joints`` names the joints in ``error`` (default: joint 1, joint 2, ...).
    """

    def __init__(self, needed: int, margin: float, joints: Optional[Sequence[str]] = None):
        self.needed = needed
        self.margin = margin
        self.joints = joints
        self.last = None       # (stamp [ns], q, v) of the last accepted sample, as lists
        self.candidate = None  # ... of the candidate stream's last sample
        self.count = 0         # its samples in a row
        self.error = None      # InputError of the last 'jump'

    def offer(self, stamp_ns: int, q: Sequence[float], v: Sequence[float]) -> str:
        """Offer a sample (stamp [ns], q (n,) [rad], v (n,) [rad/s]); say what to do with it."""
        sample = (stamp_ns, list(q), list(v))
        if self.last is None or self._excess(self.last, sample) is None:
            self._accept(sample)
            return 'continue'
        if self.candidate is not None and self._excess(self.candidate, sample) is None:
            self.count += 1
        else:
            self.count = 1
        self.candidate = sample
        if self.count >= self.needed:
            self._accept(sample)
            return 'reacquired'
        j, moved, allowed, dt = self._excess(self.last, sample)
        joint = self.joints[j] if self.joints else f'joint {j + 1}'
        self.error = InputError(
            f'joint_states position of {joint} moves {moved:.3g} rad in {dt * 1e3:.3g} '
            f'ms; its velocities allow {allowed:.3g} rad ({STATE_JUMP_VELOCITY_FACTOR:g} x '
            f'max |v| dt + state_jump_margin {self.margin:g}): re-acquiring after '
            f'{self.needed} consistent samples')
        return 'jump'

    def _accept(self, sample) -> None:
        self.last = sample
        self.candidate, self.count = None, 0

    def _excess(self, before, after):
        """Return (joint index, |dq|, allowed, dt [s]) of the worst joint beyond, or None."""
        dt = max(after[0] - before[0], 0) * 1e-9
        worst = None
        for i, (q0, q1, v0, v1) in enumerate(zip(before[1], after[1], before[2], after[2])):
            allowed = STATE_JUMP_VELOCITY_FACTOR * max(abs(v0), abs(v1)) * dt + self.margin
            moved = abs(q1 - q0)
            if not moved <= allowed and (worst is None or moved - allowed > worst[0]):
                worst = (moved - allowed, i, moved, allowed)
        return None if worst is None else (worst[1], worst[2], worst[3], dt)


class CommandRamp:
    """
    Rate bound of the realtime command: at most ``max_step`` [N m] per joint and command.

    Every command of the law moves from the command last sent by at most ``max_step``
    (so control resuming from a safe or held command ramps in, and a law whose command
    jumps is slewed); ``sent(tau)`` records every command published, safe ones included
    (the safe command itself is not bounded: it is the watchdog's stop).
    """

    def __init__(self, max_step: float, joints: int = 2):
        self.max_step = max_step
        self.last = [0.0] * joints   # nothing sent yet: the arm holds no command

    def sent(self, tau: Sequence[float]) -> None:
        """Record the command just published."""
        self.last = list(tau)

    def limit(self, tau: Sequence[float]) -> tuple:
        """Return (command to send, whether the bound changed it) for the law's ``tau``."""
        step = self.max_step
        reach = step * (1.0 + 1e-9)  # a law's command one step away is taken (round-off)
        out = [t if abs(t - last) <= reach else (last + step if t > last else last - step)
               for t, last in zip(tau, self.last)]
        return out, out != list(tau)


class InputWatchdog:
    """
    Whether the realtime controller's inputs are fresh, at a time passed in [s].

    ``state_in(t)`` and ``reference_in(t, span)`` record the steady receive times (a
    reference window covers ``span`` s ahead: it goes stale ``reference_timeout`` after
    its end). ``stale(t)`` says what the safe command is sent for: 'joint_states' when
    none came within ``state_timeout``, else 'reference' when the reference is not
    fresh, else None; before the first joint state it is None (no arm to protect yet).
    The timeouts are read from ``config`` at each call, so live parameters apply.
    """

    def __init__(self, config: SafetyConfig):
        self.config = config
        self.state_rx = None      # steady receive time of the last joint state [s]
        self.reference_rx = None  # ... of the last reference window [s]
        self.reference_span = 0.0

    def state_in(self, t: float) -> None:
        """Record a joint state received at ``t``."""
        self.state_rx = t

    def reference_in(self, t: float, span: float) -> None:
        """Record a reference window received at ``t``, ``span`` s long."""
        self.reference_rx, self.reference_span = t, span

    def reference_fresh(self, t: float) -> bool:
        """Return True if a reference came and has not timed out at ``t``."""
        return (self.reference_rx is not None and t - self.reference_rx
                <= self.reference_span + self.config.reference_timeout)

    def stale(self, t: float) -> Optional[str]:
        """Return the input that is stale at ``t`` ('joint_states', 'reference') or None."""
        if self.state_rx is None:
            return None
        if t - self.state_rx > self.config.state_timeout:
            return 'joint_states'
        return None if self.reference_fresh(t) else 'reference'
