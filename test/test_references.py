"""Reference trajectories: derivatives against finite differences, waypoints, validation."""

from dataclasses import FrozenInstanceError

import numpy as np
import pytest

from twolink_ros.core.errors import ConfigError
from twolink_ros.core.references import QuinticReference, SineReference, WaypointReference

H = 1e-6  # central-difference step [s]; truncation ~ H^2 |q'''|, round-off ~ eps / H


def central(f, t):
    """Central difference of the vector function ``f`` at ``t``."""
    return (f(t + H) - f(t - H)) / (2.0 * H)


def check_derivatives(ref, times, atol=1e-6):
    """Check v = dq/dt and a = dv/dt of ``ref.sample`` at each of ``times``."""
    for t in times:
        sample = ref.sample(t)
        np.testing.assert_allclose(sample.v, central(lambda x: ref.sample(x).q, t),
                                   rtol=0, atol=atol)
        np.testing.assert_allclose(sample.a, central(lambda x: ref.sample(x).v, t),
                                   rtol=0, atol=atol)


def test_sine_values_paper():
    """The paper's q_d = 0.5 sin t, dq_d = 0.5 cos t, ddq_d = -0.5 sin t on both joints."""
    ref = SineReference()
    for t in (0.0, 0.7, 2.0, 13.3):
        s = ref.sample(t)
        np.testing.assert_allclose(s.q, [0.5 * np.sin(t)] * 2, rtol=0, atol=1e-15)
        np.testing.assert_allclose(s.v, [0.5 * np.cos(t)] * 2, rtol=0, atol=1e-15)
        np.testing.assert_allclose(s.a, [-0.5 * np.sin(t)] * 2, rtol=0, atol=1e-15)


def test_sine_derivatives_match_finite_differences():
    """A general sine (per-joint amplitude, frequency, phase, offset) is self-consistent."""
    ref = SineReference(amplitude=(0.5, -0.3), frequency=(1.0, 2.5), phase=(0.2, -1.0),
                        offset=(0.1, 0.4))
    check_derivatives(ref, np.random.default_rng(40).uniform(0.0, 20.0, 50))
    np.testing.assert_allclose(ref.sample(0.0).q,
                               [0.1 + 0.5 * np.sin(0.2), 0.4 - 0.3 * np.sin(-1.0)])


def test_quintic_derivatives_and_endpoints():
    """Quintic: start at t0, goal at t0 + T, rest-to-rest, derivatives consistent."""
    ref = QuinticReference(start=(0.1, -0.2), goal=(0.6, 0.4), t0=1.0, duration=2.0)
    inside = np.random.default_rng(41).uniform(1.0 + 1e-3, 3.0 - 1e-3, 50)
    check_derivatives(ref, inside)
    for t, q in ((0.0, (0.1, -0.2)), (1.0, (0.1, -0.2)), (3.0, (0.6, 0.4)), (9.0, (0.6, 0.4))):
        s = ref.sample(t)
        np.testing.assert_allclose(s.q, q, atol=1e-15)
        np.testing.assert_allclose(s.v, 0.0, atol=1e-15)
        np.testing.assert_allclose(s.a, 0.0, atol=1e-15)
    mid = ref.sample(2.0)
    np.testing.assert_allclose(mid.q, [0.35, 0.1], atol=1e-15)  # symmetric blend
    # peak velocity of the minimum-jerk blend: 15/8 (goal - start) / T
    np.testing.assert_allclose(mid.v, [15 / 8 * 0.5 / 2.0, 15 / 8 * 0.6 / 2.0], rtol=1e-12)


def test_quintic_continuous_at_ends():
    """Position, velocity and acceleration are continuous where the move starts and ends."""
    ref = QuinticReference(start=(0.0, 0.0), goal=(1.0, -1.0), t0=0.5, duration=1.0)
    for edge in (0.5, 1.5):
        before, after = ref.sample(edge - 1e-7), ref.sample(edge + 1e-7)
        np.testing.assert_allclose(before.q, after.q, atol=1e-12)
        np.testing.assert_allclose(before.v, after.v, atol=1e-9)
        np.testing.assert_allclose(before.a, after.a, atol=1e-5)


TIMES = [0.0, 1.0, 2.5, 4.0]
POINTS = [[0.0, 0.0], [0.5, -0.3], [0.2, 0.4], [-0.1, 0.0]]
VELS = [[0.0, 0.0], [0.3, 0.1], [-0.2, 0.5], [0.0, 0.0]]


@pytest.mark.parametrize('velocities', [None, VELS])
def test_waypoints_pass_through_points(velocities):
    """At each waypoint time: its position, its velocity (0 by default), zero acceleration."""
    ref = WaypointReference(TIMES, POINTS, velocities)
    vels = np.zeros((4, 2)) if velocities is None else np.asarray(velocities)
    for t, p, v in zip(TIMES, POINTS, vels):
        s = ref.sample(t)
        np.testing.assert_allclose(s.q, p, atol=1e-14)
        np.testing.assert_allclose(s.v, v, atol=1e-14)
        np.testing.assert_allclose(s.a, 0.0, atol=1e-12)


@pytest.mark.parametrize('velocities', [None, VELS])
def test_waypoint_derivatives_and_continuity(velocities):
    """Inside segments v, a match finite differences; across waypoints q, v are continuous."""
    ref = WaypointReference(TIMES, POINTS, velocities)
    rng = np.random.default_rng(42)
    inside = [t for t in rng.uniform(0.0, 4.0, 80) if min(abs(t - w) for w in TIMES) > 1e-3]
    check_derivatives(ref, inside)
    for t in TIMES[1:-1]:
        before, after = ref.sample(t - 1e-8), ref.sample(t + 1e-8)
        np.testing.assert_allclose(before.q, after.q, atol=1e-7)
        np.testing.assert_allclose(before.v, after.v, atol=1e-6)


def test_waypoints_hold_outside_span():
    """Before the first and after the last waypoint the reference rests there."""
    ref = WaypointReference([1.0, 2.0], [[0.1, 0.2], [0.3, 0.4]])
    for t, p in ((0.0, [0.1, 0.2]), (1.0, [0.1, 0.2]), (2.0, [0.3, 0.4]), (50.0, [0.3, 0.4])):
        s = ref.sample(t)
        np.testing.assert_allclose(s.q, p)
        np.testing.assert_array_equal(s.v, [0.0, 0.0])
        np.testing.assert_array_equal(s.a, [0.0, 0.0])


def test_waypoints_rest_at_the_first_time_even_with_a_start_velocity():
    """At exactly the first waypoint time the reference holds it at rest (v = a = 0)."""
    ref = WaypointReference([1.0, 2.0], [[0.1, 0.2], [0.3, 0.4]],
                            velocities=[[0.5, -0.5], [0.0, 0.0]])
    s = ref.sample(1.0)
    np.testing.assert_array_equal(s.q, [0.1, 0.2])
    np.testing.assert_array_equal(s.v, [0.0, 0.0])
    np.testing.assert_array_equal(s.a, [0.0, 0.0])
    np.testing.assert_allclose(ref.sample(1.0 + 1e-9).v, [0.5, -0.5], atol=1e-6)


@pytest.mark.parametrize('times, positions, velocities, field', [
    ([0.0], [[0.0, 0.0]], None, 'reference.times'),
    ([[0.0, 1.0]], [[0.0, 0.0], [1.0, 1.0]], None, 'reference.times'),
    ([0.0, 1.0, 1.0], [[0.0, 0.0]] * 3, None, 'reference.times'),
    ([0.0, 2.0, 1.0], [[0.0, 0.0]] * 3, None, 'reference.times'),
    ([-1.0, 1.0], [[0.0, 0.0]] * 2, None, r'reference.times\[0\]'),
    ([0.0, 1.0], [[0.0, 0.0]], None, 'reference.positions'),
    ([0.0, 1.0], [[], []], None, 'reference.positions'),  # (3 values: a 3-joint arm)
    ([0.0, 1.0], [0.0, 0.0], None, 'reference.positions'),
    ([0.0, 1.0], [[0.0, 0.0]] * 2, [[0.0, 0.0]], 'reference.velocities'),
    ([0.0, float('nan')], [[0.0, 0.0]] * 2, None, 'reference'),
    ([0.0, 1.0], [[0.0, float('inf')]] * 2, None, 'reference'),
    ([0.0, 1.0], [[0.0, 0.0]] * 2, [[0.0, float('nan')]] * 2, 'reference'),
])
def test_bad_waypoints_rejected(times, positions, velocities, field):
    """Malformed waypoints raise ConfigError whose message starts with the field."""
    with pytest.raises(ConfigError, match=f'^{field}'):
        WaypointReference(times, positions, velocities)


def test_a_negative_waypoint_time_is_the_parameters_bound():
    """
    The schema and the node refuse it naming the parameter, the declared range says >= 0.

    Regression: only the reference refused it, as ``reference.times[0]`` without its node,
    and the range declared to ROS (and docs/PARAMETERS.md) had no bound.
    """
    from twolink_ros.core.builders import validate_node
    from twolink_ros.core.params import TRAJECTORY
    spec = next(s for s in TRAJECTORY if s.name == 'waypoints.times')
    assert spec.bounds_text() == '>= 0'
    with pytest.raises(ConfigError) as err:
        validate_node('trajectory', {'type': 'waypoints', 'waypoints.times': [-1.0, 1.0]})
    assert str(err.value) == 'trajectory.waypoints.times[0]: must be >= 0, got -1.0'


@pytest.mark.parametrize('kwargs, field', [
    ({'amplitude': (0.5,)}, 'reference.amplitude'),
    ({'frequency': (1.0, float('nan'))}, r'reference.frequency\[1\]'),
    ({'phase': 'zero'}, 'reference.phase'),
    ({'offset': (0.0, float('inf'))}, r'reference.offset\[1\]'),
])
def test_bad_sine_rejected(kwargs, field):
    """Bad sine parameters: the message starts with the field."""
    with pytest.raises(ConfigError, match=f'^{field}'):
        SineReference(**kwargs)


@pytest.mark.parametrize('kwargs, field', [
    ({'duration': 0.0}, 'reference.duration'),
    ({'duration': -1.0}, 'reference.duration'),
    ({'duration': float('nan')}, 'reference.duration'),
    ({'t0': float('inf')}, 'reference.t0'),
    ({'goal': (1.0, 2.0, 3.0)}, 'reference.goal'),
    ({'start': (float('nan'), 0.0)}, r'reference.start\[0\]'),
])
def test_bad_quintic_rejected(kwargs, field):
    """Bad quintic parameters: the message starts with the field."""
    with pytest.raises(ConfigError, match=f'^{field}'):
        QuinticReference(**kwargs)


def test_references_keep_floats_and_tuples_of_two_floats():
    """Lists, scalars and ints given to a reference become tuples of two floats and floats."""
    quintic = QuinticReference(start=[0, 1], goal=0.5, t0=1)
    assert (quintic.start, quintic.goal, quintic.t0) == ((0.0, 1.0), (0.5, 0.5), 1.0)
    assert type(quintic.t0) is float
    sine = SineReference(amplitude=1, frequency=[2, 3], phase=0, offset=[0.5, 0])
    assert (sine.amplitude, sine.frequency, sine.phase, sine.offset) == (
        (1.0, 1.0), (2.0, 3.0), (0.0, 0.0), (0.5, 0.0))
    for ref in (quintic, sine):
        for name in ('start', 'goal', 'amplitude', 'frequency', 'phase', 'offset'):
            if hasattr(ref, name):
                assert all(type(v) is float for v in getattr(ref, name)), name


@pytest.mark.parametrize('ref, name', [
    (SineReference(), 'amplitude'), (QuinticReference(), 'goal'),
    (WaypointReference([0.0, 1.0], [[0.0, 0.0], [1.0, 1.0]]), 'times')])
def test_reference_configs_are_frozen(ref, name):
    """A sine reference caches its arrays (``_arrays``): no assignment may bypass that."""
    with pytest.raises(FrozenInstanceError):
        setattr(ref, name, getattr(ref, name))


def test_waypoints_are_copied_and_compared_by_identity():
    """
    Copy the waypoints given, and compare and hash by identity.

    A caller's later change to its lists moves nothing; two references of equal arrays
    compare without numpy's ambiguous-truth error.
    """
    times, positions = [0.0, 1.0], [[0.0, 0.0], [1.0, 1.0]]
    ref = WaypointReference(times, positions)
    before = ref.sample(0.5)
    times[1], positions[1][0] = 4.0, 9.0
    after = ref.sample(0.5)
    assert np.array_equal(before.q, after.q) and np.array_equal(before.v, after.v)
    assert isinstance(ref.times, np.ndarray) and ref.times.dtype == float
    twin = WaypointReference([0.0, 1.0], [[0.0, 0.0], [1.0, 1.0]])
    assert ref == ref and ref != twin
    assert len({ref, twin}) == 2


def test_waypoint_shape_error_gives_both_shapes():
    """The positions error names the expected and the given shape."""
    with pytest.raises(ConfigError, match=r'^reference\.positions: expected shape \(2, 2\), '
                                          r'got \(1, 2\)$'):
        WaypointReference([0.0, 1.0], [[0.0, 0.0]])


def test_references_of_seven_joints():
    """Every reference takes one value per joint for any number of joints."""
    n = 7
    sine = SineReference(amplitude=[0.1 * i for i in range(n)], frequency=1.0, phase=0.0,
                         offset=[0.2] * n)
    quintic = QuinticReference(start=[0.0] * n, goal=[0.1 * i for i in range(n)])
    waypoints = WaypointReference([0.0, 1.0], [[0.0] * n, [0.5] * n])
    for ref in (sine, quintic, waypoints):
        assert ref.n == n
        sample = ref.sample(0.4)
        assert sample.q.shape == sample.v.shape == sample.a.shape == (n,)
    assert sine.sample(1.0).q[3] == pytest.approx(0.2 + 0.3 * np.sin(1.0))
    with pytest.raises(ConfigError, match=r'^reference\.offset: expected 7 values like '
                                          r'amplitude, frequency, got 2$'):
        SineReference(amplitude=[0.1] * n, frequency=[1.0] * n, phase=0.0, offset=(0.0, 0.0))
