"""
core/safety.py at its boundaries: the values a mutation run found no test pinned.

Each test states a documented bound or rule at the exact value where it flips
(docs/MUTATION.md lists the mutants each one kills).
"""

import dataclasses

import numpy as np
import pytest
from twolink_ros.core.errors import ConfigError, InputError
from twolink_ros.core.safety import (check_magnitude, check_reference_jump, CommandRamp,
                                     InputWatchdog, ReferenceGate, SafetyConfig, StateGate)

MS = 1_000_000  # [ns]


def test_inputs_beyond_a_million_are_refused():
    """The magnitude bound is 1e6 (rad, rad/s, rad/s^2): 1e6 passes, 1.5e6 does not."""
    check_magnitude('joint_states.velocity', [1e6, -1e6])
    check_magnitude('joint_states.velocity', np.full(9, 1e6))  # the array path
    for x in ([1.5e6, 0.0], np.full(9, -1.5e6)):
        with pytest.raises(InputError, match=r'^joint_states\.velocity: value beyond \+-1e\+06'):
            check_magnitude('joint_states.velocity', x)


def test_state_gate_allows_twice_the_larger_speed_times_dt_plus_the_margin():
    """1 rad/s over 10 ms allows 2 x 1 x 0.01 + 0.05 = 0.07 rad, from either sample's speed."""
    gate = StateGate(3, 0.05)
    assert gate.offer(0, [0.0, 0.0], [1.0, 0.0]) == 'continue'
    assert gate.offer(10 * MS, [0.0699, 0.0], [0.0, 0.0]) == 'continue'  # the first's speed
    assert gate.offer(20 * MS, [0.1399, 0.0], [-1.0, 0.0]) == 'continue'  # the second's
    assert gate.offer(30 * MS, [0.2100, 0.0], [1.0, 0.0]) == 'jump'
    assert str(gate.error) == (
        'joint_states position of joint 1 moves 0.0701 rad in 10 ms; its velocities allow '
        '0.07 rad (2 x max |v| dt + state_jump_margin 0.05): re-acquiring after 3 '
        'consistent samples')


def test_safety_config_is_frozen():
    """Its bounds are checked when it is built: a field set afterwards would skip them."""
    config = SafetyConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.state_timeout = 1e9


@pytest.mark.parametrize('changes, message', [
    ({'reacquire_samples': 1}, 'reacquire_samples: must be >= 2, <= 100, got 1'),
    ({'safe_damping': -1.0}, 'safe_damping: must be >= 0, <= 100, got -1.0'),
    ({'safe_mode': 'brake'},
     "safe_mode: must be one of ['damping', 'gravity', 'zero'], got 'brake'"),
    ({'max_torque_step': 2.0}, 'max_torque_step: must be > 0, <= 1 (beyond it a larger '
                               'change per command (1000 N m/s at 1 kHz) is a step, not a '
                               'ramp), got 2.0'),
])
def test_safety_config_errors_are_one_line_from_the_field(changes, message):
    """The whole message, from the field's name on (a node prefixes its section)."""
    with pytest.raises(ConfigError) as err:
        SafetyConfig(**changes)
    assert str(err.value) == message


def test_two_reacquire_samples_are_enough():
    """The message that jumped and one that continues it: the least re-acquisition."""
    assert SafetyConfig(reacquire_samples=2).reacquire_samples == 2


def test_changes_name_exactly_the_fields_that_differ():
    """What a live change logs: 'name old -> new' of each changed field, in field order."""
    before = SafetyConfig()
    after = SafetyConfig(state_timeout=0.05, safe_mode='damping')
    assert before.changes(after) == ['state_timeout 0.02 -> 0.05',
                                     "safe_mode 'zero' -> 'damping'"]
    assert before.changes(SafetyConfig()) == []


def test_reference_jump_inside_a_window_of_two_points():
    """Two points: the second is checked against the first, with or without a previous."""
    window = np.array([[0.0, 0.0], [0.5, 0.0]])
    for previous in (None, np.array([0.0, 0.0])):
        with pytest.raises(InputError) as err:
            check_reference_jump(previous, window, 0.2)
        assert str(err.value) == 'reference jumps by 0.5 rad (> max_reference_jump 0.2)'


def test_reference_jump_is_between_points_not_between_joints():
    """Joints far apart that stay where they are do not jump."""
    check_reference_jump(np.array([0.0, 1.0]), np.array([[0.0, 1.0], [0.0, 1.0]]), 0.2)


def test_a_reference_moving_exactly_the_bound_is_taken():
    """max_reference_jump is the largest move accepted (0.25: exact in binary)."""
    check_reference_jump(np.array([0.0, 0.0]), np.array([0.25, -0.25]), 0.25)
    check_reference_jump(np.array([0.0, 0.0]), np.array([[0.25, 0.0], [0.5, 0.0]]), 0.25)


def test_magnitude_of_a_window_of_points():
    """A reference window (P, n) of more than 8 values is checked whole, in one line."""
    window = np.zeros((5, 2))
    check_magnitude('reference.positions', window)
    window[3, 1] = 2e6
    with pytest.raises(InputError, match=r'^reference\.positions: value beyond'):
        check_magnitude('reference.positions', window)


def tracked_gate(bound=0.2):
    """Return a ReferenceGate (3 in a row) tracking a reference at (0, 0)."""
    gate = ReferenceGate(3, bound)
    assert [gate.offer([0.0, 0.0], [0.0, 0.0]) for _ in range(3)] == [
        'pending', 'pending', 'reacquired']
    return gate


def test_reference_gate_jump_error_says_how_it_resumes():
    gate = tracked_gate()
    assert gate.offer([0.5, 0.0], [0.5, 0.0]) == 'jump'
    assert str(gate.error) == ('reference jumps by 0.5 rad (> max_reference_jump 0.2): '
                               're-acquiring after 3 consistent messages')


def test_reference_gate_continues_a_move_of_exactly_the_bound():
    """As check_reference_jump: a move of max_reference_jump continues (0.25: exact)."""
    gate = tracked_gate(0.25)
    assert gate.offer([0.25, -0.25], [0.25, -0.25]) == 'continue'


def test_state_gate_error_names_the_joint():
    """The joints given name the joint in the error (default: joint 1, joint 2, ...)."""
    gate = StateGate(3, 0.05, ['shoulder', 'elbow'])
    gate.offer(0, [0.0, 0.0], [0.0, 0.0])
    assert gate.offer(10 * MS, [0.0, 1.0], [0.0, 0.0]) == 'jump'
    assert str(gate.error).startswith('joint_states position of elbow moves 1 rad in 10 ms')


def test_state_gate_at_exactly_the_allowed_move_and_at_one_stamp():
    """A move of exactly what is allowed continues; at the same stamp only the margin is."""
    gate = StateGate(3, 0.25)
    gate.offer(0, [0.0, 0.0], [0.0, 0.0])
    assert gate.offer(10 * MS, [0.25, 0.0], [0.0, 0.0]) == 'continue'  # 0.25: exact
    fast = [1e6, 0.0]  # 2 x 1e6 rad/s x 1 ns would allow 2e-3 rad more
    assert gate.offer(10 * MS, [0.5 + 1e-3, 0.0], fast) == 'jump'
    assert 'allow 0.25 rad' in str(gate.error)


@pytest.mark.parametrize('moves, named', [((1.0, 0.6), 'joint 1'), ((1.0, 1.2), 'joint 2'),
                                          ((1.0, 1.0), 'joint 1')])
def test_state_gate_names_the_joint_furthest_beyond(moves, named):
    """Of the joints beyond, the one with the largest excess; the first of equal ones."""
    gate = StateGate(3, 0.25)
    gate.offer(0, [0.0, 0.0], [0.0, 0.0])
    assert gate.offer(10 * MS, list(moves), [0.0, 0.0]) == 'jump'
    assert str(gate.error).startswith(f'joint_states position of {named} moves ')


def test_state_gate_error_gives_the_time_in_ms():
    gate = StateGate(3, 0.05)
    gate.offer(0, [0.0, 0.0], [0.0, 0.0])
    gate.offer(999 * MS, [1.0, 0.0], [0.0, 0.0])
    assert ' moves 1 rad in 999 ms;' in str(gate.error)


def test_ramp_starts_from_zero_torque():
    """Nothing sent yet: the first command of the law ramps in from 0 N m."""
    assert CommandRamp(0.1).limit([0.5, -0.5]) == ([0.1, -0.1], True)
    assert CommandRamp(0.1).limit([0.05, -0.1]) == ([0.05, -0.1], False)


def test_inputs_are_fresh_at_exactly_their_timeout():
    """At the timeout itself still fresh (binary-exact times: 10.02 - 10.0 < 0.02 in floats)."""
    dog = InputWatchdog(SafetyConfig(state_timeout=0.25, reference_timeout=0.5))
    dog.state_in(8.0)
    dog.reference_in(8.0, 0.25)
    assert dog.reference_fresh(8.75) and dog.stale(8.25) is None
    assert dog.stale(8.25 + 2 ** -40) == 'joint_states'
    assert not dog.reference_fresh(8.75 + 2 ** -40)
