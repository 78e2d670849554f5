"""Disturbance profiles: values, the sum of a set, deterministic noise, validation."""

from dataclasses import FrozenInstanceError
import itertools

import numpy as np
import pytest

from twolink_ros.core.disturbances import (DisturbanceConfig, DisturbanceSet, Impulse, Noise,
                                           Pulse, Sine, Step)
from twolink_ros.core.errors import ConfigError

DT = 1e-3  # the paper scenario's control period [s]


def grid(t0, t1):
    """Control instants k * DT in [t0, t1), from integer nanoseconds as the plant stamps."""
    return [k * 1_000_000 * 1e-9 for k in range(int(round(t0 / DT)), int(round(t1 / DT)))]


def test_pulse_values():
    """Pulse: amplitude on the half-open window [start, start + width), zero elsewhere."""
    p = Pulse(start=6.0, width=0.1, amplitude=(0.5, -0.25))
    for t, expect in ((0.0, 0.0), (5.999, 0.0), (6.0, 1.0), (6.05, 1.0), (6.0999, 1.0),
                      (6.1, 0.0), (7.0, 0.0)):
        np.testing.assert_array_equal(p.value(t), np.array([0.5, -0.25]) * expect)


def test_pulse_seen_for_width_over_period_samples():
    """On the 1 kHz grid the 0.1 s paper pulse is held for exactly 100 control periods."""
    p = Pulse(start=6.0, width=0.1, amplitude=(0.5, 0.5))
    on = [t for t in grid(5.0, 7.0) if p.value(t)[0] != 0.0]
    assert len(on) == 100
    assert on[0] == pytest.approx(6.0) and on[-1] == pytest.approx(6.099)


def test_impulse_area():
    """Impulse: area / width inside the window; sampled and held, it delivers ``area``."""
    imp = Impulse(time=2.0, width=0.01, area=(0.05, -0.02))
    np.testing.assert_allclose(imp.value(2.005), [5.0, -2.0])
    np.testing.assert_array_equal(imp.value(1.999), [0.0, 0.0])
    np.testing.assert_array_equal(imp.value(2.01), [0.0, 0.0])
    delivered = sum(imp.value(t) * DT for t in grid(1.0, 3.0))
    np.testing.assert_allclose(delivered, [0.05, -0.02], rtol=1e-12)


def test_step_values():
    """Step: zero before ``start``, ``amplitude`` from ``start`` on."""
    st = Step(start=1.5, amplitude=(0.2, -0.1))
    np.testing.assert_array_equal(st.value(1.4999), [0.0, 0.0])
    np.testing.assert_array_equal(st.value(1.5), [0.2, -0.1])
    np.testing.assert_array_equal(st.value(1e6), [0.2, -0.1])


def test_sine_values():
    """Sine: amplitude sin(frequency (t - start)) from ``start`` on, zero before."""
    sn = Sine(start=1.0, amplitude=(0.3, 0.1), frequency=2.0)
    np.testing.assert_array_equal(sn.value(0.5), [0.0, 0.0])
    for t in (1.0, 1.3, 4.2):
        np.testing.assert_allclose(sn.value(t), np.array([0.3, 0.1]) * np.sin(2.0 * (t - 1.0)),
                                   rtol=0, atol=1e-15)


def test_noise_deterministic_by_seed_and_time():
    """The draw at t depends on (seed, t) only: order of calls and instances do not matter."""
    a, b = Noise(std=(0.1, 0.2), seed=7), Noise(std=(0.1, 0.2), seed=7)
    times = grid(0.0, 0.05)
    forward = [a.value(t) for t in times]
    backward = [b.value(t) for t in reversed(times)][::-1]
    np.testing.assert_array_equal(forward, backward)
    np.testing.assert_array_equal(a.value(0.013), a.value(0.013))
    assert not np.array_equal(a.value(0.013), a.value(0.014))
    assert not np.array_equal(a.value(0.013), Noise(std=(0.1, 0.2), seed=8).value(0.013))
    # the same instant stamped through float arithmetic maps to the same nanosecond
    np.testing.assert_array_equal(a.value(0.1 + 0.2), a.value(0.3))


def test_noise_statistics():
    """Over 20 000 instants the sample mean and std match (0, std) within 4 sigma."""
    noise = Noise(std=(0.1, 0.5), seed=3)
    draws = np.array([noise.value(t) for t in grid(0.0, 20.0)])
    n = len(draws)
    std = np.array([0.1, 0.5])
    assert np.all(np.abs(draws.mean(axis=0)) < 4.0 * std / np.sqrt(n))
    assert np.all(np.abs(draws.std(axis=0) / std - 1.0) < 4.0 / np.sqrt(2.0 * n))
    corr = np.corrcoef(draws[:-1, 0], draws[1:, 0])[0, 1]
    assert abs(corr) < 4.0 / np.sqrt(n)  # independent from one instant to the next


def test_zero_noise_is_zero():
    """A zero standard deviation contributes exactly nothing."""
    np.testing.assert_array_equal(Noise(seed=5).value(1.234), [0.0, 0.0])


def test_set_is_sum_of_profiles():
    """DisturbanceSet.value is the sum of its five profiles at every instant."""
    parts = {'pulse': Pulse(1.0, 0.5, (0.5, 0.1)), 'impulse': Impulse(1.2, 0.01, (0.01, 0.0)),
             'step': Step(0.5, (0.1, -0.1)), 'sine': Sine(0.0, (0.2, 0.3), 1.5),
             'noise': Noise((0.01, 0.02), 1)}
    dset = DisturbanceSet(**parts)
    for t in grid(0.0, 2.0)[::37]:
        np.testing.assert_allclose(dset.value(t), sum(p.value(t) for p in parts.values()),
                                   rtol=0, atol=1e-15)
    np.testing.assert_array_equal(DisturbanceSet().value(6.05), [0.0, 0.0])


@pytest.mark.parametrize('on', list(itertools.product((False, True), repeat=5)))
def test_set_sums_its_active_profiles_as_the_sum_of_all_five(on):
    """Skipping the zero profiles (value samples only the active ones) changes no bit."""
    active = (Pulse(1.0, 0.5, (0.5, -0.1)), Impulse(1.2, 0.01, (0.01, -0.003)),
              Step(0.5, (0.1, -0.1)), Sine(0.0, (0.2, -0.3), 1.5), Noise((0.01, 0.02), 1))
    parts = [p if flag else type(p)() for p, flag in zip(active, on)]
    dset = DisturbanceSet(*parts)
    for t in grid(0.0, 2.0)[::13]:
        full = parts[0].value(t) + parts[1].value(t) + parts[2].value(t) + parts[3].value(t) \
            + parts[4].value(t)
        np.testing.assert_array_equal(dset.value(t), full)


def test_shortest_width_counts_active_features_only():
    """Only pulses and impulses with a nonzero amplitude/area set the shortest width."""
    assert DisturbanceSet().shortest_width() == float('inf')
    assert DisturbanceSet(pulse=Pulse(width=0.1, amplitude=(0.5, 0.0))).shortest_width() == 0.1
    both = DisturbanceSet(pulse=Pulse(width=0.1, amplitude=(0.5, 0.0)),
                          impulse=Impulse(width=0.002, area=(0.0, 0.01)))
    assert both.shortest_width() == 0.002


def test_config_samples_torque_and_tip():
    """DisturbanceConfig.sample returns (joint torque, tip force) at t."""
    cfg = DisturbanceConfig(torque=DisturbanceSet(step=Step(0.0, (0.1, 0.2))),
                            tip=DisturbanceSet(step=Step(1.0, (0.0, 3.0))))
    tau_d, tip = cfg.sample(0.5)
    np.testing.assert_array_equal(tau_d, [0.1, 0.2])
    np.testing.assert_array_equal(tip, [0.0, 0.0])
    np.testing.assert_array_equal(cfg.sample(1.0)[1], [0.0, 3.0])


NAN, INF = float('nan'), float('inf')


@pytest.mark.parametrize('cls, kwargs, field', [
    (Pulse, {'width': 0.0}, 'pulse.width'),
    (Pulse, {'width': -0.1}, 'pulse.width'),
    (Pulse, {'start': NAN}, 'pulse.start'),
    (Pulse, {'amplitude': ()}, 'pulse.amplitude'),
    (Pulse, {'amplitude': (0.5, INF)}, r'pulse.amplitude\[1\]'),
    (Impulse, {'width': 0.0}, 'impulse.width'),
    (Impulse, {'time': INF}, 'impulse.time'),
    (Impulse, {'area': 'big'}, 'impulse.area'),
    (Step, {'start': 'soon'}, 'step.start'),
    (Step, {'amplitude': []}, 'step.amplitude'),
    (Sine, {'start': NAN}, 'sine.start'),
    (Sine, {'frequency': -1.0}, 'sine.frequency'),
    (Sine, {'amplitude': (NAN, 0.0)}, r'sine.amplitude\[0\]'),
    (Noise, {'std': (-0.1, 0.0)}, r'noise.std\[0\]'),
    (Noise, {'std': (0.1, NAN)}, r'noise.std\[1\]'),
    (Noise, {'seed': -1}, 'noise.seed'),
    (Noise, {'seed': 1.5}, 'noise.seed'),
])
def test_validation_names_field(cls, kwargs, field):
    """Each bad profile parameter raises ConfigError whose message starts with its name."""
    with pytest.raises(ConfigError, match=f'^{field}'):
        cls(**kwargs)


@pytest.mark.parametrize('seed', [NAN, INF, 'seven', None])
def test_noise_seed_not_a_number_named(seed):
    """
    A non-numeric or non-finite seed is a ConfigError naming noise.seed.

    Regression: int() used to raise OverflowError, ValueError or TypeError with no
    field name.
    """
    with pytest.raises(ConfigError, match='^noise.seed: '):
        Noise(seed=seed)


def test_noise_draw_is_the_generator_of_seed_and_nanoseconds():
    """The draw at t is std * default_rng([seed, t in integer ns]).standard_normal(2)."""
    noise = Noise(std=(1.0, 2.0), seed=7)
    for t, ns in ((0.013, 13_000_000), (2.5, 2_500_000_000), (0.1 + 0.2, 300_000_000)):
        expected = np.array([1.0, 2.0]) * np.random.default_rng([7, ns]).standard_normal(2)
        np.testing.assert_array_equal(noise.value(t), expected)


@pytest.mark.parametrize('cls, numbers, vectors', [
    (Pulse, ('start', 'width'), ('amplitude',)),
    (Impulse, ('time', 'width'), ('area',)),
    (Step, ('start',), ('amplitude',)),
    (Sine, ('start', 'frequency'), ('amplitude',)),
    (Noise, (), ('std',)),
])
def test_profiles_keep_floats_and_tuples_of_two_floats(cls, numbers, vectors):
    """Ints and numpy scalars become floats, a list or a scalar a tuple of two floats."""
    kwargs = dict.fromkeys(numbers, np.float32(0.25))
    kwargs.update(dict.fromkeys(vectors, 1))  # one number for both axes
    profile = cls(**kwargs)
    for name in numbers:
        assert type(getattr(profile, name)) is float and getattr(profile, name) == 0.25, name
    for name in vectors:
        assert getattr(profile, name) == (1.0, 1.0), name
        assert all(type(v) is float for v in getattr(profile, name)), name
    assert profile.active and profile.value(10.0).shape == (2,)
    listed = cls(**dict.fromkeys(vectors, [0.5, 0.25]))
    assert getattr(listed, vectors[0]) == (0.5, 0.25)
    if cls is Noise:
        seeded = Noise(seed=3.0)
        assert type(seeded.seed) is int and seeded.seed == 3


@pytest.mark.parametrize('obj, name', [
    (Pulse(), 'amplitude'), (Impulse(), 'area'), (Step(), 'amplitude'), (Sine(), 'amplitude'),
    (Noise(), 'std'), (DisturbanceSet(), 'pulse'), (DisturbanceConfig(), 'torque')])
def test_disturbances_are_frozen(obj, name):
    """
    Profiles, sets and configs are immutable.

    A set caches which of its profiles are active (``_active``); an assignment to a
    profile or a set would be ignored by that cache, so none is allowed.
    """
    with pytest.raises(FrozenInstanceError):
        setattr(obj, name, getattr(obj, name))


def test_default_config_has_no_disturbance():
    """DisturbanceConfig() holds two empty sets: zero joint torque and zero tip force."""
    cfg = DisturbanceConfig()
    assert cfg.torque == DisturbanceSet() and cfg.tip == DisturbanceSet()
    for part in cfg.sample(6.05):
        np.testing.assert_array_equal(part, [0.0, 0.0])


def test_a_set_has_one_size_of_any_number_of_axes():
    """Active profiles agree on the axes (one per joint); inactive ones follow; sized(n)."""
    seven = DisturbanceSet(pulse=Pulse(amplitude=[0.1] * 7), noise=Noise(std=[0.01] * 7))
    assert seven.size == 7 and seven.value(6.05).shape == (7,)
    assert seven.step.amplitude == (0.0,) * 7
    with pytest.raises(ConfigError, match=r'^step\.amplitude: expected 2 values like the '
                                          r'other active profiles, got 3$'):
        DisturbanceSet(pulse=Pulse(amplitude=(0.5, 0.5)), step=Step(amplitude=(1.0, 2.0, 3.0)))
    assert DisturbanceSet().sized(7).value(0.0).shape == (7,)
    with pytest.raises(ConfigError, match=r'^torque\.pulse\.amplitude: expected 7 values, '
                                          r'got 2$'):
        DisturbanceSet(pulse=Pulse(amplitude=(0.5, 0.5))).sized(7, 'torque.')
