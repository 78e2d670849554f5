"""
The controller node's safety decisions (core/command_guard.py), without a graph.

``CommandGuard`` gets what the node gets (stamps [ns], steady times [s], joint vectors)
and sends through plain callables: here lists that collect what would be published,
logged and failed. The paper's arm with ABSMC's default gains and the default
``SafetyConfig`` (max_torque_step 0.2 N m, reacquire_samples 5, max_stamp_age 0.5 s,
max_future_stamp 0.5 s, state_timeout 0.02 s, reference_timeout 0.1 s).
"""

import math

import numpy as np
import pytest
from twolink_ros.core.command_guard import (CommandGuard, COUNTERS, ERROR, INFO, OK, REJECTED,
                                            WARN)
from twolink_ros.core.controllers import AbsmcGains, Controller
from twolink_ros.core.errors import InputError
from twolink_ros.core.safety import SafetyConfig
from twolink_ros.core.stability import divergence, DIVERGENCE_BOUND
from twolink_ros.core.windows import NS, SampleWindow

JOINTS = ('joint1', 'joint2')
MS = 1_000_000                 # ns
T0 = 1_700_000_000 * NS        # a realtime stamp [ns]
REF = [0.1, 0.1, 0.0, 0.0, 0.0, 0.0]  # one reference point: q_d, dq_d, ddq_d
ZERO = [0.0, 0.0]


class Guard(CommandGuard):
    """A guard whose publish, log and fail go into lists (``sent``, ``logs``, ``failed``)."""

    def __init__(self, mode='realtime', safety=SafetyConfig(), controller=None):
        self.sent, self.logs, self.failed = [], [], []
        super().__init__(controller or Controller(AbsmcGains()), safety, JOINTS, mode,
                         publish=lambda stamp, tau: self.sent.append((stamp, tau)),
                         log=lambda level, text: self.logs.append((level, text)),
                         fail=self.failed.append)


def trajectory(*points):
    """Return the ``ref`` dict of a reference message of these position points (P, 2)."""
    positions = np.array(points, dtype=float)
    return {'positions': positions, 'velocities': np.zeros_like(positions),
            'accelerations': np.zeros_like(positions)}


def window(stamp, *rows):
    """Return a SampleWindow of ``rows`` (3n floats each), 10 ms apart from ``stamp``."""
    return SampleWindow([stamp + 10 * MS * k for k in range(len(rows))], list(rows))


def tracking(mode='realtime', **safety):
    """Return a guard whose reference window (REF at T0) came at steady time 0."""
    guard = Guard(mode, SafetyConfig(**safety))
    guard.reference_window(window(T0, REF), 0.0)
    return guard


def steady(guard, q=ZERO, steps=25) -> int:
    """Compute ``steps`` commands 1 ms apart from T0 (past the ramp); return the next stamp."""
    for k in range(steps):
        guard.compute(T0 + k * MS, q, ZERO, REF)
    return T0 + steps * MS


# --- joint states ----------------------------------------------------------------------

def test_a_joint_state_beyond_the_magnitude_bound_is_refused_by_field():
    guard = Guard()
    with pytest.raises(InputError, match=r'^joint_states.position: value beyond'):
        guard.check_state(T0, [2e6, 0.0], ZERO, T0)
    with pytest.raises(InputError, match=r'^joint_states.velocity: value beyond'):
        guard.check_state(T0, ZERO, [0.0, math.nan], T0)
    guard.check_state(T0, [1e6, -1e6], [1e6, 0.0], T0)


def test_a_realtime_stamp_must_follow_the_last_accepted_one():
    guard = Guard()
    guard.check_state(T0, ZERO, ZERO, T0)
    guard.check_state(T0, ZERO, ZERO, T0)  # nothing accepted yet: the same stamp again
    assert guard.state_in(T0, ZERO, ZERO, 0.0) is None  # no reference yet
    with pytest.raises(InputError) as err:
        guard.check_state(T0, ZERO, ZERO, T0)
    assert str(err.value) == (f'joint_states stamp {T0} ns is not after the last one '
                              f'({T0} ns)')
    guard.check_state(T0 + 1, ZERO, ZERO, T0)


def test_a_realtime_stamp_within_max_future_stamp_ahead_and_max_stamp_age_behind():
    guard = Guard(safety=SafetyConfig(max_future_stamp=0.3, max_stamp_age=0.4))
    guard.check_state(T0 + 300 * MS, ZERO, ZERO, T0)  # exactly at each bound: taken
    guard.check_state(T0 - 400 * MS, ZERO, ZERO, T0)
    with pytest.raises(InputError) as err:
        guard.check_state(T0 + 300 * MS + 1, ZERO, ZERO, T0)
    assert str(err.value) == 'joint_states stamp is 0.300 s in the future'
    with pytest.raises(InputError) as err:
        guard.check_state(T0 - 1234 * MS, ZERO, ZERO, T0)
    assert str(err.value) == 'joint_states stamp is 1.234 s old (> max_stamp_age 0.4 s)'
    with pytest.raises(InputError, match='old'):
        guard.check_state(T0 - 400 * MS - 1, ZERO, ZERO, T0)


def test_lockstep_checks_no_stamp_against_a_clock():
    guard = Guard('lockstep')
    guard.check_state(5, ZERO, ZERO, None)  # sim time: any stamp; the join orders them
    guard.check_state(5, ZERO, ZERO, None)


def test_a_joint_state_is_computed_with_the_reference_point_at_its_stamp():
    guard = Guard()
    later = [0.2, 0.2, 0.0, 0.0, 0.0, 0.0]
    guard.reference_window(window(T0, REF, later), 0.0)
    assert guard.state_in(T0 + 10 * MS, ZERO, ZERO, 0.0) == later
    assert guard.last_state == (ZERO, ZERO) and guard.last_state_stamp == T0 + 10 * MS
    # A reference window is fresh over its span (10 ms) plus reference_timeout (0.1 s).
    assert guard.state_in(T0 + 20 * MS, ZERO, ZERO, 0.105) == later
    assert guard.state_in(T0 + 30 * MS, ZERO, ZERO, 0.115) is None
    assert guard.last_state_stamp == T0 + 30 * MS  # taken all the same


def test_a_joint_state_jump_is_rejected_and_the_last_state_kept():
    guard = tracking()
    guard.state_in(T0, ZERO, ZERO, 0.0)
    assert guard.state_in(T0 + MS, [0.5, 0.0], ZERO, 0.0) is None
    assert guard.last_state == (ZERO, ZERO) and guard.last_state_stamp == T0
    assert guard.counters['rejected_inputs'] == 1
    assert guard.last_error.startswith('joint_states position of joint1 moves 0.5 rad')
    assert guard.logs == [(REJECTED, f'rejected input: {guard.last_error}')]


def test_a_joint_state_stream_elsewhere_is_reacquired_and_integrates_nothing():
    guard = tracking()
    guard.state_in(T0, ZERO, ZERO, 0.0)
    stamp = steady(guard)
    estimate = guard.controller.state
    verdicts = [guard.state_in(stamp + k * MS, [0.5, 0.0], ZERO, 0.0) for k in range(5)]
    assert verdicts[:4] == [None] * 4 and verdicts[4] == REF
    assert guard.counters['state_reacquisitions'] == 1
    assert guard.counters['rejected_inputs'] == 4
    assert guard.logs[-1] == (WARN, 'joint_states re-acquired elsewhere: 5 consistent '
                                    'samples in a row; ramping the command in (<= 0.2 N m '
                                    'per command)')
    assert guard.last_state == ([0.5, 0.0], ZERO)
    guard.compute(stamp + 100 * MS, ZERO, ZERO, REF)  # 100 ms later: nothing integrated
    assert guard.controller.state == estimate
    for k in range(5):  # and elsewhere again: each re-acquisition counted
        guard.state_in(stamp + (200 + k) * MS, [1.0, 0.0], ZERO, 0.0)
    assert guard.counters['state_reacquisitions'] == 2


# --- references ------------------------------------------------------------------------

def test_a_reference_beyond_the_magnitude_bound_is_refused_by_field():
    guard = Guard()
    ref = trajectory([0.0, 0.0])
    ref['accelerations'] = np.array([[0.0, 3e6]])
    with pytest.raises(InputError, match=r'^reference.accelerations: value beyond'):
        guard.check_reference([T0], ref, False, T0)


def test_lockstep_reference_may_not_jump_from_the_last_point_taken():
    guard = Guard('lockstep')
    assert guard.check_reference([1, 2], trajectory([0.0, 0.0], [0.2, 0.0]), False,
                                 None) == [1, 2]
    assert guard.take_reference(np.array([[0.0, 0.0], [0.2, 0.0]]))
    assert guard.last_reference_q.tolist() == [0.2, 0.0]
    guard.check_reference([3], trajectory([0.4, -0.0]), False, None)  # exactly the bound
    with pytest.raises(InputError, match=r'reference jumps by 0.3 rad'):
        guard.check_reference([3], trajectory([0.5, 0.0]), False, None)
    with pytest.raises(InputError, match=r'reference jumps by 0.3 rad'):
        guard.check_reference([3, 4], trajectory([0.2, 0.0], [0.2, 0.3]), False, None)


def test_realtime_reference_points_continue_each_other_and_the_gate_judges_the_first():
    guard = Guard()
    guard.take_reference(np.array([[0.0, 0.0]]))
    # Far from the last point: the gate's decision, not a refusal here.
    assert guard.check_reference([T0], trajectory([0.9, 0.0]), False, T0) == [T0]
    with pytest.raises(InputError, match=r'reference jumps by 0.3 rad'):
        guard.check_reference([T0, T0 + MS], trajectory([0.9, 0.0], [0.6, 0.0]), False, T0)


def test_a_realtime_reference_of_a_zero_stamp_starts_now():
    guard = Guard()
    stamps = guard.check_reference([0, 10 * MS], trajectory(ZERO, ZERO), True, T0)
    assert stamps == [T0, T0 + 10 * MS]
    with pytest.raises(InputError, match='reference ends'):  # not zero: stamps of 1970
        guard.check_reference([0, 10 * MS], trajectory(ZERO, ZERO), False, T0)


def test_a_realtime_reference_may_end_at_most_max_stamp_age_ago():
    guard = Guard(safety=SafetyConfig(max_stamp_age=0.4))
    assert guard.check_reference([T0 - 500 * MS, T0 - 400 * MS], trajectory(ZERO, ZERO),
                                 False, T0) == [T0 - 500 * MS, T0 - 400 * MS]
    with pytest.raises(InputError) as err:
        guard.check_reference([T0 - 2000 * MS, T0 - 1250 * MS], trajectory(ZERO, ZERO),
                              False, T0)
    assert str(err.value) == 'reference ends 1.250 s ago (> max_stamp_age 0.4 s)'
    with pytest.raises(InputError):
        guard.check_reference([T0 - 400 * MS - 1], trajectory(ZERO), False, T0)


def test_the_first_reference_is_acquired_after_n_consistent_messages():
    guard = Guard()
    taken = [guard.take_reference(np.array([[0.01 * k, 0.0]])) for k in range(5)]
    assert taken == [False] * 4 + [True]
    assert guard.last_reference_q.tolist() == [0.04, 0.0]
    assert guard.counters['reacquisitions'] == 0  # the first acquisition is no re-
    assert guard.logs == [(INFO, 'reference acquired: 5 consistent messages in a row; '
                                 'ramping the command in (<= 0.2 N m per command)')]
    assert guard.counters['rejected_inputs'] == 0


def test_a_reference_jump_is_rejected_then_reacquired_with_integration_skipped():
    guard = tracking()
    for k in range(5):
        guard.take_reference(np.array([[0.0, 0.0]]))
    stamp = steady(guard)
    estimate = guard.controller.state
    taken = [guard.take_reference(np.array([[0.5, 0.0]])) for _ in range(5)]
    assert taken == [False] * 4 + [True]
    assert guard.counters['rejected_inputs'] == 1  # the jump; then pending
    assert guard.last_error == ('reference jumps by 0.5 rad (> max_reference_jump 0.2): '
                                're-acquiring after 5 consistent messages')
    assert guard.counters['reacquisitions'] == 1
    assert guard.logs[-1] == (INFO, 'reference re-acquired: 5 consistent messages in a '
                                    'row; ramping the command in (<= 0.2 N m per command)')
    assert guard.last_reference_q.tolist() == [0.5, 0.0]
    guard.compute(stamp + 50 * MS, ZERO, ZERO, REF)
    assert guard.controller.state == estimate
    for _ in range(5):  # and a jump again: each re-acquisition counted
        guard.take_reference(np.array([[1.0, 0.0]]))
    assert guard.counters['reacquisitions'] == 2


def test_a_refused_reference_breaks_the_row_of_a_reacquisition():
    guard = Guard()
    for k in range(4):
        guard.take_reference(np.array([[0.0, 0.0]]))
    guard.refuse_reference(InputError('reference: malformed'))
    assert guard.last_error == 'reference: malformed'
    assert guard.counters['rejected_inputs'] == 1
    assert not guard.take_reference(np.array([[0.0, 0.0]]))  # the row starts again
    lockstep = Guard('lockstep')
    lockstep.refuse_reference(InputError('x'))
    assert lockstep.counters['rejected_inputs'] == 1 and lockstep.gate.count == 0


def test_lockstep_takes_every_checked_reference():
    guard = Guard('lockstep')
    assert guard.take_reference(np.array([[0.0, 0.0], [0.9, 0.9]]))
    assert guard.last_reference_q.tolist() == [0.9, 0.9] and guard.logs == []


# --- commands --------------------------------------------------------------------------

def test_lockstep_publishes_the_laws_command():
    guard = Guard('lockstep')
    law = Controller(AbsmcGains())
    out, tau = guard.compute(T0, ZERO, ZERO, REF)
    assert guard.sent == [(T0, law.step(T0 * 1e-9, ZERO, ZERO, REF).tau)] == [(T0, tau)]
    assert out.e1 == [-0.1, -0.1]
    assert guard.counters['steps'] == 1 and guard.last_e1 == [-0.1, -0.1]


def test_a_stamp_not_after_the_last_command_is_rejected():
    guard = Guard('lockstep')
    guard.compute(T0, ZERO, ZERO, REF)
    assert guard.compute(T0, ZERO, ZERO, REF) is None
    assert guard.last_error == f'stamp {T0} ns is not after the last one ({T0} ns)'
    assert len(guard.sent) == 1 and guard.counters['steps'] == 1
    assert guard.compute(T0 + 1, ZERO, ZERO, REF) is not None


def test_a_time_the_law_refuses_is_rejected_and_nothing_sent():
    guard = Guard('lockstep')
    guard.controller.step(T0 * 1e-9 + 1.0, ZERO, ZERO, REF)  # the law's time is ahead
    assert guard.compute(T0, ZERO, ZERO, REF) is None
    assert guard.last_error.startswith('time went backwards')
    assert guard.sent == [] and guard.last_stamp is None
    assert guard.counters == {**dict.fromkeys(COUNTERS, 0), 'rejected_inputs': 1}


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_a_non_finite_signal_resets_the_law_and_sends_nothing(mode):
    guard = tracking(mode)
    stamp = steady(guard)
    assert guard.controller.state != (0.0, 0.0)
    assert guard.compute(stamp, ZERO, ZERO, [math.inf, *REF[1:]]) is None
    assert guard.last_error == 'non-finite control signal: controller state reset'
    assert guard.controller.state == (0.0, 0.0) and len(guard.sent) == 25
    assert guard.last_stamp == stamp - MS


def test_lockstep_stops_a_run_whose_error_exceeds_a_turn():
    guard = Guard('lockstep')
    assert guard.compute(NS, [DIVERGENCE_BOUND, 0.0], ZERO, [0.0] * 6) is not None
    beyond = -DIVERGENCE_BOUND - 1e-9
    assert guard.compute(2 * NS, [0.0, beyond], ZERO, [0.0] * 6) is None
    assert guard.failed == [f'run diverged at t = 2 s: '
                            f'{divergence([0.0, abs(beyond)], joints=JOINTS)}']
    assert 'joint2' in guard.failed[0]
    assert len(guard.sent) == 1 and guard.counters['steps'] == 1
    assert guard.last_stamp == 2 * NS  # that stamp was computed: not computed again
    realtime = tracking()
    assert realtime.compute(T0, [0.0, 7.0], ZERO, [0.0] * 6) is not None  # a real arm
    assert realtime.failed == []


def test_realtime_commands_ramp_from_the_last_one_sent_and_integrate_nothing_then():
    guard = tracking()
    law = Controller(AbsmcGains())
    goal = law.step(T0 * 1e-9, ZERO, ZERO, REF).tau  # 3.828, 0.924
    steady(guard, steps=20)
    taus = [tau for _, tau in guard.sent]
    assert taus[0] == [0.2, 0.2] and taus[4] == pytest.approx([1.0, 0.924])
    assert all(abs(b - a) <= 0.2 + 1e-9 for s, t in zip(taus, taus[1:]) for a, b in zip(s, t))
    assert taus[18] == pytest.approx([3.8, 0.924]) and taus[19] == goal
    # Over every ramped command nothing is integrated; after the law's own, it is.
    assert guard.controller.state == (0.0, 0.0)
    guard.compute(T0 + 20 * MS, ZERO, ZERO, REF)
    assert guard.controller.state != (0.0, 0.0)
    lockstep = Guard('lockstep')
    assert lockstep.compute(T0, ZERO, ZERO, REF)[1] == goal  # lockstep: not ramped


def test_steps_and_saturated_steps_are_counted_and_the_worst_error_kept():
    guard = Guard('lockstep')
    saturating = [0.5, -1.0, 0.0, 0.0, 0.0, 0.0]
    guard.compute(NS // 2, ZERO, ZERO, saturating)
    assert guard.diagnosis()[:2] == (WARN, 'saturating')
    assert guard.diagnosis()[:2] == (OK, 'tracking')
    guard.compute(NS, ZERO, ZERO, saturating)
    guard.compute(2 * NS, ZERO, ZERO, [0.2, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert guard.counters['steps'] == 3 and guard.counters['saturated_steps'] == 2
    diagnosis = guard.diagnosis()
    assert (diagnosis.level, diagnosis.message) == (WARN, 'saturating')
    assert diagnosis.values['joint1 |e1| [rad]'] == '0.2'
    assert diagnosis.values['joint2 |e1| [rad]'] == '0'
    assert diagnosis.values['joint1 max |e1| last 1 s [rad]'] == '0.5'
    assert diagnosis.values['joint2 max |e1| last 1 s [rad]'] == '1'
    assert guard.diagnosis().values['joint2 max |e1| last 1 s [rad]'] == '0'  # a new period


# --- the watchdog ----------------------------------------------------------------------

def test_nothing_is_sent_before_the_first_joint_state():
    guard = Guard()
    guard.tick(100.0, T0)
    assert guard.sent == [] and guard.counters['safe_commands'] == 0


@pytest.mark.parametrize('mode, gravity', [('zero', False), ('gravity', True),
                                           ('damping', True)])
def test_stale_joint_states_send_the_safe_command_and_say_so_once(mode, gravity):
    guard = tracking(safe_mode=mode, safe_damping=2.0)
    q, v = [0.3, 0.2], [1.0, -1.0]
    guard.state_in(T0, q, v, 0.0)
    guard.tick(0.02, T0 + 20 * MS)  # exactly the timeout: fresh
    assert guard.sent == [] and guard.stale is None
    guard.tick(0.03, T0 + 30 * MS)
    guard.tick(0.04, T0 + 40 * MS)
    g = Controller(AbsmcGains()).model.gravity(np.array(q)).tolist()
    safe = g if gravity else [0.0, 0.0]  # dq held at 0: no damping from a stale one
    assert guard.sent == [(T0 + 30 * MS, safe), (T0 + 40 * MS, safe)]
    assert guard.counters['stale_events'] == 1 and guard.counters['safe_commands'] == 2
    assert guard.logs == [(WARN, f'joint_states stale: sending the safe command ({mode})')]
    assert guard.diagnosis()[:2] == (ERROR, 'joint_states stale')


def test_a_stale_reference_sends_the_damping_of_the_last_velocity():
    guard = tracking(safe_mode='damping', safe_damping=2.0)
    q, v = [0.3, 0.2], [1.0, -1.0]
    guard.state_in(T0, q, v, 0.09)
    guard.tick(0.1, T0)  # the reference came at 0: fresh to 0.1 s
    assert guard.sent == []
    guard.tick(0.101, T0 + MS)
    g = Controller(AbsmcGains()).model.gravity(np.array(q))
    assert guard.sent == [(T0 + MS, pytest.approx((g - 2.0 * np.array(v)).tolist()))]
    assert guard.logs == [(WARN, 'reference stale: sending the safe command (damping)')]
    assert guard.stale == 'reference'
    guard.tick(0.111, T0 + 2 * MS)  # then joint_states too: another event
    assert guard.logs[-1] == (WARN, 'joint_states stale: sending the safe command (damping)')
    assert guard.counters['stale_events'] == 2 and guard.counters['safe_commands'] == 2


def test_control_resumes_from_the_safe_command_ramped_and_says_so():
    guard = tracking(safe_mode='gravity')
    q = [0.3, 0.2]
    guard.state_in(T0, q, ZERO, 0.0)
    steady(guard, q, steps=30)
    estimate = guard.controller.state
    guard.tick(1.0, T0 + 40 * MS)
    safe = guard.sent[-1][1]
    guard.reference_window(window(T0, REF), 1.0)
    assert guard.state_in(T0 + 50 * MS, q, ZERO, 1.0) == REF
    guard.compute(T0 + 50 * MS, q, ZERO, REF)
    assert guard.logs[-1] == (INFO, 'joint_states fresh again: control resumed')
    assert guard.stale is None and guard.diagnosis()[:2] == (OK, 'tracking')
    law = guard.sent[-1][1]
    assert all(abs(a - b) <= 0.2 + 1e-9 for a, b in zip(law, safe)) and law != safe
    assert guard.controller.state == estimate  # nothing integrated over the gap


def test_a_reference_that_timed_out_is_acquired_again_not_a_jump():
    guard = tracking()
    for _ in range(5):
        guard.take_reference(np.array([[0.0, 0.0]]))
    guard.tick(0.2, T0)  # no joint state yet: nothing sent, but the reference is lost
    assert guard.sent == []
    taken = [guard.take_reference(np.array([[0.5, 0.0]])) for _ in range(5)]
    assert taken == [False] * 4 + [True] and guard.counters['rejected_inputs'] == 0
    assert guard.counters['reacquisitions'] == 1


# --- health and live safety ------------------------------------------------------------

def test_diagnosis_levels_in_order_of_what_matters():
    guard = tracking()
    assert guard.diagnosis() == (OK, 'tracking', {
        **dict.fromkeys(COUNTERS, 0), 'joint1 |e1| [rad]': '0', 'joint2 |e1| [rad]': '0',
        'joint1 max |e1| last 1 s [rad]': '0', 'joint2 max |e1| last 1 s [rad]': '0',
        'last rejected input': '', 'last safety change': ''})
    guard.reject(InputError('bad'))
    rejected = guard.diagnosis()
    assert rejected[:2] == (WARN, 'rejected input')
    assert rejected.values['last rejected input'] == 'bad'
    assert guard.diagnosis().values['last rejected input'] == ''  # a good period clears it
    guard.reject(InputError('bad'))
    guard._window['saturated'] = 1
    assert guard.diagnosis()[:2] == (WARN, 'saturating')
    guard.state_in(T0, ZERO, ZERO, 0.0)
    guard.reject(InputError('worse'))
    guard.set_safety(SafetyConfig(max_torque_step=0.5))
    guard.tick(1.0, T0)
    first = guard.diagnosis()
    assert first[:2] == (ERROR, 'joint_states stale')
    assert first.values['last rejected input'] == 'worse'
    assert guard.diagnosis().values['last rejected input'] == 'worse'  # kept while stale


def test_a_live_safety_change_is_logged_counted_and_said_by_two_diagnoses():
    guard = tracking()
    assert not guard.set_safety(SafetyConfig())
    assert guard.logs == [] and guard.counters['safety_changes'] == 0
    assert guard.set_safety(SafetyConfig(max_torque_step=0.5, reacquire_samples=3))
    text = 'safety.reacquire_samples 5 -> 3, safety.max_torque_step 0.2 -> 0.5'
    assert guard.logs == [(WARN, f'safety parameter changed live: {text}')]
    assert guard.counters['safety_changes'] == 1
    assert [guard.diagnosis()[:2] for _ in range(3)] == [
        (WARN, 'safety parameter changed live')] * 2 + [(OK, 'tracking')]
    assert guard.diagnosis().values['last safety change'] == text
    assert guard.set_safety(SafetyConfig())  # and back: another change
    assert guard.counters['safety_changes'] == 2


def test_live_safety_parameters_apply_to_every_decision():
    guard = tracking()
    guard.set_safety(SafetyConfig(max_torque_step=0.5, reacquire_samples=2,
                                  max_reference_jump=0.6, state_jump_margin=0.4,
                                  state_timeout=0.5, reference_timeout=1.0,
                                  max_stamp_age=0.1))
    assert guard.compute(T0, ZERO, ZERO, REF)[1] == [0.5, 0.5]  # the ramp's new step
    assert [guard.take_reference(np.array([[0.0, 0.0]])) for _ in range(2)] == [False, True]
    assert guard.take_reference(np.array([[0.55, 0.0]]))  # within the new jump bound
    guard.state_in(T0, ZERO, ZERO, 0.0)
    assert guard.state_in(T0 + MS, [0.35, 0.0], ZERO, 0.0) == REF  # the new margin
    guard.tick(0.45, T0)  # the new timeouts
    assert guard.stale is None and guard.sent[1:] == []
    with pytest.raises(InputError, match='max_stamp_age 0.1 s'):
        guard.check_state(T0 + 2 * MS, ZERO, ZERO, T0 + 202 * MS)
