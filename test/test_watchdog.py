"""The realtime controller's input watchdog (core.safety.InputWatchdog), time passed in."""

import dataclasses

from twolink_ros.core.safety import InputWatchdog, SafetyConfig

CONFIG = SafetyConfig(state_timeout=0.02, reference_timeout=0.1)


def test_nothing_is_stale_before_the_first_joint_state():
    dog = InputWatchdog(CONFIG)
    assert dog.stale(100.0) is None           # no arm to protect yet
    assert not dog.reference_fresh(100.0)     # but no reference is fresh either


def test_joint_states_go_stale_after_their_timeout_and_come_back():
    dog = InputWatchdog(CONFIG)
    dog.reference_in(10.0, 0.0)
    dog.state_in(10.0)
    assert dog.stale(10.02) is None           # at the timeout: still fresh
    assert dog.stale(10.0201) == 'joint_states'
    dog.state_in(10.03)
    assert dog.stale(10.04) is None


def test_joint_states_stale_wins_over_the_reference():
    dog = InputWatchdog(CONFIG)
    dog.state_in(0.0)
    assert dog.stale(0.01) == 'reference'     # a state, never a reference
    assert dog.stale(1.0) == 'joint_states'


def test_a_reference_window_is_fresh_over_its_span_plus_the_timeout():
    dog = InputWatchdog(CONFIG)
    dog.reference_in(5.0, 0.5)                # a window half a second ahead
    assert dog.reference_fresh(5.6)
    assert not dog.reference_fresh(5.6001)
    dog.state_in(5.59)
    assert dog.stale(5.6) is None
    dog.state_in(5.61)
    assert dog.stale(5.61) == 'reference'


def test_live_timeouts_apply_at_the_next_check():
    dog = InputWatchdog(CONFIG)
    dog.state_in(0.0)
    dog.reference_in(0.0, 0.0)
    assert dog.stale(0.05) == 'joint_states'
    dog.config = dataclasses.replace(CONFIG, state_timeout=0.1)
    assert dog.stale(0.05) is None
