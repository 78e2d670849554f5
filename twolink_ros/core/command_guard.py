"""
The controller node's safety decisions on plain values: what is taken, what goes out.

``CommandGuard`` holds what the controller node (``ros/controller_node.py``) decides
around the law, apart from rclpy so that it is tested without a graph: the realtime
stamp checks (order, future, age), which reference and joint state are taken
(``ReferenceGate``, ``StateGate``: re-acquisition), which command goes out when (the
law's, ramped by ``CommandRamp`` in realtime, or ``safe_torque`` while an input is
stale), when the law integrates nothing (``skip_interval``), the lockstep divergence
stop, the counters and the health of ``/diagnostics``, and a live change of a safety
parameter. The node passes stamps [ns], steady times [s] and joint vectors, and three
callables: ``publish(stamp_ns, tau)`` sends a command (a list of n floats, always
finite), ``log(level, text)`` logs (``INFO``, ``WARN``, or ``REJECTED``: a rejected
input, logged at WARN and throttled by the node), ``fail(reason)`` stops a lockstep run
(exit code 1).
"""

from itertools import chain
import math
from typing import Callable, NamedTuple, Optional, Sequence

import numpy as np

from twolink_ros.core.errors import InputError
from twolink_ros.core.safety import (check_magnitude, check_reference_jump, CommandRamp,
                                     InputWatchdog, ReferenceGate, safe_torque, SafetyConfig,
                                     StateGate)
from twolink_ros.core.stability import divergence, DIVERGENCE_BOUND
from twolink_ros.core.windows import NS, SampleWindow

# Log levels of ``log``; ``OK``, ``WARN`` and ``ERROR`` are those of ``diagnosis``.
INFO, WARN, REJECTED = 'info', 'warn', 'rejected'
OK, ERROR = 'ok', 'error'

COUNTERS = ('steps', 'rejected_inputs', 'saturated_steps', 'safe_commands', 'stale_events',
            'reacquisitions', 'state_reacquisitions', 'safety_changes')


class Diagnosis(NamedTuple):
    """The controller's health over the last period: level (``OK``, ...), message, values."""

    level: str
    message: str
    values: dict


class CommandGuard:
    """
    The safety decisions of one controller (``mode`` 'lockstep' or 'realtime').

    Its inputs in the order the node calls them: ``check_state`` and ``state_in`` for a
    joint state (realtime; lockstep joins it with its reference first),
    ``check_reference`` and ``take_reference`` for a reference message, then
    ``reference_window`` (realtime), ``compute`` for one command, ``tick`` for the
    watchdog (realtime), ``reject`` for an input the node could not decode,
    ``diagnosis`` once a period and ``set_safety`` for live safety parameters.
    ``counters`` (of ``COUNTERS``) and ``last_error`` are what ``diagnosis`` reports.
    """

    def __init__(self, controller, safety: SafetyConfig, joints: Sequence[str], mode: str,
                 publish: Callable, log: Callable, fail: Callable):
        self.controller = controller
        self.safety = safety
        self.joints = joints
        self.realtime = mode == 'realtime'
        self.publish, self.log, self.fail = publish, log, fail
        self.watchdog = InputWatchdog(safety)  # realtime: steady receive times
        self.gate = ReferenceGate(safety.reacquire_samples, safety.max_reference_jump)
        self.state_gate = StateGate(safety.reacquire_samples, safety.state_jump_margin,
                                    joints)
        self.ramp = CommandRamp(safety.max_torque_step, len(joints))
        self.reference = None         # realtime: SampleWindow of reference points
        self.last_reference_q = None  # last point of the last reference taken
        self.last_state = None        # (q, v) of the last accepted joint state
        self.last_state_stamp = None  # ... its stamp [ns]
        self.last_stamp = None        # stamp of the last computed command [ns]
        self.stale = None             # what is stale ('joint_states', 'reference'), or None
        self.counters = dict.fromkeys(COUNTERS, 0)
        self.last_error = None        # text of the last rejected input
        self.last_safety_change = None  # 'safety.name old -> new, ...' of the last change
        self.last_e1 = (0.0,) * len(joints)
        self._repeat_safety_change = False
        self._window = self._new_window()

    # --- inputs ------------------------------------------------------------------------
    def check_state(self, stamp: int, q: Sequence[float], v: Sequence[float],
                    now_ns: Optional[int]) -> None:
        """
        Raise InputError unless a joint state may be used (``reject`` it then).

        q, v: n floats [rad, rad/s]; realtime: its ``stamp`` [ns] must follow the last
        accepted one and lie within ``max_future_stamp`` ahead and ``max_stamp_age``
        behind ``now_ns``, the controller's clock (None in lockstep).
        """
        check_magnitude('joint_states.position', q)
        check_magnitude('joint_states.velocity', v)
        if not self.realtime:
            return
        if self.last_state_stamp is not None and stamp <= self.last_state_stamp:
            raise InputError(f'joint_states stamp {stamp} ns is not after the last one '
                             f'({self.last_state_stamp} ns)')
        ahead = stamp - now_ns
        if ahead > self.safety.max_future_stamp * NS:
            raise InputError(f'joint_states stamp is {ahead * 1e-9:.3f} s in the future')
        if -ahead > self.safety.max_stamp_age * NS:
            raise InputError(f'joint_states stamp is {-ahead * 1e-9:.3f} s old (> '
                             f'max_stamp_age {self.safety.max_stamp_age:g} s)')

    def state_in(self, stamp: int, q: Sequence[float], v: Sequence[float], now: float):
        """
        Take a checked realtime joint state received at steady time ``now`` [s].

        Return the reference point to compute with at its stamp (3n floats), or None:
        the sample is rejected (a jump, ``StateGate``) or the reference is not fresh.
        """
        verdict = self.state_gate.offer(stamp, q, v)
        if verdict == 'jump':
            self.reject(self.state_gate.error)
            return None
        if verdict == 'reacquired':
            self.counters['state_reacquisitions'] += 1
            self.log(WARN, f'joint_states re-acquired elsewhere: {self.state_gate.needed} '
                           f'consistent samples in a row; ramping the command in (<= '
                           f'{self.safety.max_torque_step:g} N m per command)')
            self.controller.skip_interval()
        self.last_state, self.last_state_stamp = (q, v), stamp
        self.watchdog.state_in(now)
        if self.watchdog.reference_fresh(now):
            return self.reference.at(stamp)
        return None

    def check_reference(self, stamps: Sequence[int], ref: dict, zero_stamp: bool,
                        now_ns: Optional[int]) -> list:
        """
        Raise InputError unless a reference message may be used; return its stamps.

        ``ref``: 'positions', 'velocities', 'accelerations', each (P, n), one row per
        stamp [ns]. Its points must continue each other (and lockstep: the last point
        taken); realtime: a ``zero_stamp`` header means now (``now_ns``, the
        controller's clock: ROS convention, joint_trajectory_controller's), and the
        window must not end more than ``max_stamp_age`` before now. A message refused,
        here or where it was read, goes to ``refuse_reference``.
        """
        for field, x in ref.items():
            check_magnitude(f'reference.{field}', x)
        positions = ref['positions']
        bound = self.safety.max_reference_jump
        if not self.realtime:
            check_reference_jump(self.last_reference_q, positions, bound)
            return stamps
        # The window's own points must continue each other; its first point is judged
        # against the tracked reference by the gate (``take_reference``).
        check_reference_jump(None, positions, bound)
        if zero_stamp:
            stamps = [now_ns + s for s in stamps]
        age = now_ns - stamps[-1]
        if age > self.safety.max_stamp_age * NS:
            raise InputError(f'reference ends {age * 1e-9:.3f} s ago (> max_stamp_age '
                             f'{self.safety.max_stamp_age:g} s)')
        return stamps

    def refuse_reference(self, err) -> None:
        """Reject a reference message; realtime: it breaks a re-acquisition's row."""
        if self.realtime:
            self.gate.broken()
        self.reject(err)

    def take_reference(self, positions: np.ndarray) -> bool:
        """
        Return True if a checked reference message's points (P, n) [rad] are used.

        Realtime: by ``ReferenceGate`` (a jump is rejected, a candidate pending until
        it is re-acquired, which ramps the command in); lockstep: always.
        """
        if self.realtime:
            tracked_before = self.gate.last is not None
            verdict = self.gate.offer(positions[0].tolist(), positions[-1].tolist())
            if verdict == 'jump':
                self.reject(self.gate.error)
            if verdict in ('jump', 'pending'):
                return False  # the tracked reference, if any, stays until its timeout
            if verdict == 'reacquired':
                self.counters['reacquisitions'] += tracked_before
                self.log(INFO, f'reference {"re-" if tracked_before else ""}acquired: '
                               f'{self.gate.needed} consistent messages in a row; ramping '
                               f'the command in (<= {self.safety.max_torque_step:g} N m per '
                               'command)')
                self.controller.skip_interval()
        self.last_reference_q = positions[-1]
        return True

    def reference_window(self, window: SampleWindow, now: float) -> None:
        """Track a realtime reference window taken at steady time ``now`` [s]."""
        self.reference = window
        self.watchdog.reference_in(now, window.span_ns * 1e-9)

    def reject(self, err) -> None:
        """Count and log an input that is not used (``err``: why, one line)."""
        self.counters['rejected_inputs'] += 1
        self._window['rejected'] = True
        self.last_error = str(err)
        self.log(REJECTED, f'rejected input: {err}')

    # --- commands ----------------------------------------------------------------------
    def compute(self, stamp: int, q: Sequence[float], v: Sequence[float],
                ref: Sequence[float]):
        """
        Compute and publish the command of ``stamp`` [ns]; return (law output, tau sent).

        q, v: n floats, ``ref`` 3n (checked finite where they entered). None if the
        command is not computed: a stamp not after the last one, an input the law
        refuses, a non-finite signal (the law's state is reset), lockstep: a tracking
        error beyond ``DIVERGENCE_BOUND`` (the run fails). Realtime: the command moves
        by at most ``max_torque_step`` from the last one sent, and the law integrates
        nothing over a command so bounded.
        """
        if self.last_stamp is not None and stamp <= self.last_stamp:
            self.reject(InputError(f'stamp {stamp} ns is not after the last one '
                                   f'({self.last_stamp} ns)'))
            return None
        try:
            out = self.controller.step(stamp * 1e-9, q, v, ref)
        except InputError as err:
            self.reject(err)
            return None
        if not all(map(math.isfinite, chain(out.e1, out.e2, out.s, out.phi_hat, out.tau))):
            # Never keep a state that made a non-finite signal: restart the estimate.
            self.controller.reset()
            self.reject(InputError('non-finite control signal: controller state reset'))
            return None
        self.last_stamp = stamp
        e1 = out.e1
        if not self.realtime and max(map(abs, e1)) > DIVERGENCE_BOUND:
            # The simulated arm is lost: the run stops (exit 1) rather than go on.
            self.fail(f'run diverged at t = {stamp * 1e-9:g} s: '
                      f'{divergence([abs(e) for e in e1], joints=self.joints)}')
            return None
        tau = out.tau
        if self.realtime:
            tau, ramped = self.ramp.limit(tau)
            if ramped:  # the law's command was not applied: no adaptation over it
                self.controller.skip_interval()
        self._send(stamp, tau)  # first: the plant waits for it
        self.counters['steps'] += 1
        window = self._window
        if any(out.saturated):
            self.counters['saturated_steps'] += 1
            window['saturated'] = True
        self.last_e1 = e1
        window['max_e1'] = [max(m, abs(e)) for m, e in zip(window['max_e1'], e1)]
        if self.stale is not None:
            self.log(INFO, f'{self.stale} fresh again: control resumed')
            self.stale = None
        return out, tau

    def tick(self, now: float, now_ns: int) -> None:
        """
        Run the realtime watchdog at steady time ``now`` [s]: the safe command if stale.

        A reference not fresh is re-acquired when it comes back (not a jump); while
        joint_states or the reference is stale, the safe command of ``safe_mode`` is
        published stamped ``now_ns`` (the controller's clock) and the law integrates
        nothing over it.
        """
        if not self.watchdog.reference_fresh(now):
            self.gate.lost()  # what comes next is acquired anew, not a jump
        stale = self.watchdog.stale(now)
        if stale is None:
            return  # nothing is stale, or nothing ever arrived (no arm to protect yet)
        if self.stale != stale:
            self.counters['stale_events'] += 1
            self.log(WARN, f'{stale} stale: sending the safe command '
                           f'({self.safety.safe_mode})')
            self.stale = stale
        q, v = map(np.array, self.last_state)  # stale only after a joint state came
        if stale == 'joint_states':
            v = np.zeros_like(v)  # dq is no longer measured: no damping from a stale one
        controller = self.controller
        tau = safe_torque(self.safety, controller.model, q, v, controller.torque_limit,
                          controller.gravity_compensation)
        self.counters['safe_commands'] += 1
        self._send(now_ns, tau.tolist())
        # Control resumes from what was sent: the ramp bounds every command; the law
        # integrates nothing over the gap.
        controller.skip_interval()

    def _send(self, stamp: int, tau: list) -> None:
        if self.realtime:
            self.ramp.sent(tau)
        self.publish(stamp, tau)

    # --- health and live safety --------------------------------------------------------
    def diagnosis(self) -> Diagnosis:
        """Return the health of the period since the last call and start the next one."""
        w = self._window
        if not w['rejected'] and self.stale is None:
            self.last_error = None  # a whole period of good input: nothing to report
        if self.stale is not None:
            level, message = ERROR, f'{self.stale} stale'
        elif w['safety_changed']:
            level, message = WARN, 'safety parameter changed live'
        elif w['saturated']:
            level, message = WARN, 'saturating'
        elif w['rejected']:
            level, message = WARN, 'rejected input'
        else:
            level, message = OK, 'tracking'
        values = {**self.counters,
                  **{f'{j} |e1| [rad]': f'{abs(e):.6g}'
                     for j, e in zip(self.joints, self.last_e1)},
                  **{f'{j} max |e1| last 1 s [rad]': f'{e:.6g}'
                     for j, e in zip(self.joints, w['max_e1'])},
                  'last rejected input': self.last_error or '',
                  'last safety change': self.last_safety_change or ''}
        self._window = self._new_window()
        # A live safety change is reported at once and by the next period too.
        self._window['safety_changed'] = self._repeat_safety_change
        self._repeat_safety_change = False
        return Diagnosis(level, message, values)

    def set_safety(self, safety: SafetyConfig) -> bool:
        """
        Apply live safety parameters; return True if a field changed.

        A change on a running arm is logged at WARN, counted, and said by the
        diagnosis the node publishes at once and by the next one.
        """
        changes = self.safety.changes(safety)
        if changes:
            self.last_safety_change = ', '.join(f'safety.{c}' for c in changes)
            self.counters['safety_changes'] += 1
            self._window['safety_changed'] = self._repeat_safety_change = True
            self.log(WARN, f'safety parameter changed live: {self.last_safety_change}')
        self.safety = safety
        self.watchdog.config = safety
        self.gate.needed = self.state_gate.needed = safety.reacquire_samples
        self.gate.bound = safety.max_reference_jump
        self.state_gate.margin = safety.state_jump_margin
        self.ramp.max_step = safety.max_torque_step
        return bool(changes)

    def _new_window(self) -> dict:
        # What /diagnostics reports of the last period.
        return {'rejected': False, 'saturated': False, 'safety_changed': False,
                'max_e1': [0.0] * len(self.joints)}
