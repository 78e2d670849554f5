"""
External disturbances as functions of time, for the joints and for the tip.

Each profile is sampled at the control instants and held (zero-order hold) by the
plant, so a feature shorter than one control period is not seen: widths are checked
against the period where the period is known (``Scenario``).
The joint disturbance ``tau_d`` is a load torque in the sense of eq. (1); the tip force
adds to the contact force ``h_e`` and reaches the joints as J^T(q) h_e, eq. (36).
"""

from collections import Counter
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from twolink_ros.core.errors import ConfigError
from twolink_ros.core.validate import bounded, check_fields, finite, vector


def _axes(name: str, value) -> tuple:
    """One value per axis, any number of axes; a number is the paper arm's two."""
    return vector(name, value, size=2 if np.isscalar(value) else None)


@dataclass(frozen=True)
class Pulse:
    """``amplitude`` (per axis) for start <= t < start + width."""

    start: float = 6.0
    width: float = bounded(0.1, minimum=0.0, exclusive=True)
    amplitude: tuple = (0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, 'start', finite('pulse.start', self.start))
        check_fields(self, 'pulse.')
        object.__setattr__(self, 'amplitude', _axes('pulse.amplitude', self.amplitude))

    @property
    def active(self) -> bool:
        """Whether the profile can be non-zero (its ``amplitude`` is)."""
        return any(self.amplitude)

    def on(self, t: float) -> bool:
        """Tell whether ``t`` [s] is in the window start <= t < start + width."""
        return self.start <= t < self.start + self.width

    def value(self, t: float) -> np.ndarray:
        """Value at ``t`` [s]."""
        return np.asarray(self.amplitude) if self.on(t) else np.zeros(len(self.amplitude))


@dataclass(frozen=True)
class Impulse:
    """An approximate Dirac impulse: ``area`` (per axis, N m s) spread over ``width`` s."""

    time: float = 6.0
    width: float = bounded(0.01, minimum=0.0, exclusive=True)
    area: tuple = (0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, 'time', finite('impulse.time', self.time))
        check_fields(self, 'impulse.')
        object.__setattr__(self, 'area', _axes('impulse.area', self.area))

    @property
    def active(self) -> bool:
        """Whether the profile can be non-zero (its ``area`` is)."""
        return any(self.area)

    def value(self, t: float) -> np.ndarray:
        """Value at ``t`` [s]: area / width inside the window, else zero."""
        on = self.time <= t < self.time + self.width
        return np.asarray(self.area) / self.width if on else np.zeros(len(self.area))


@dataclass(frozen=True)
class Step:
    """``amplitude`` for t >= start."""

    start: float = 0.0
    amplitude: tuple = (0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, 'start', finite('step.start', self.start))
        object.__setattr__(self, 'amplitude', _axes('step.amplitude', self.amplitude))

    @property
    def active(self) -> bool:
        """Whether the profile can be non-zero (its ``amplitude`` is)."""
        return any(self.amplitude)

    def value(self, t: float) -> np.ndarray:
        """Value at ``t`` [s]."""
        return np.asarray(self.amplitude) if t >= self.start else np.zeros(len(self.amplitude))


@dataclass(frozen=True)
class Sine:
    """``amplitude sin(frequency (t - start))`` for t >= start; frequency in rad/s."""

    start: float = 0.0
    amplitude: tuple = (0.0, 0.0)
    frequency: float = bounded(1.0, minimum=0.0)

    def __post_init__(self):
        object.__setattr__(self, 'start', finite('sine.start', self.start))
        object.__setattr__(self, 'amplitude', _axes('sine.amplitude', self.amplitude))
        check_fields(self, 'sine.')

    @property
    def active(self) -> bool:
        """Whether the profile can be non-zero (its ``amplitude`` is)."""
        return any(self.amplitude)

    def value(self, t: float) -> np.ndarray:
        """Value at ``t`` [s]."""
        if t < self.start:
            return np.zeros(len(self.amplitude))
        return np.asarray(self.amplitude) * np.sin(self.frequency * (t - self.start))


@dataclass(frozen=True)
class Noise:
    """
    Zero-mean Gaussian noise with standard deviation ``std`` per axis.

    The draw at time t depends only on (seed, t in ns), so a replay or a second node
    computing the same instant gets the same value; no generator state is shared.
    """

    std: tuple = bounded((0.0, 0.0), minimum=0.0)
    seed: int = bounded(0, minimum=0)

    def __post_init__(self):
        object.__setattr__(self, 'std', _axes('noise.std', self.std))
        check_fields(self, 'noise.')

    @property
    def active(self) -> bool:
        """Whether the profile can be non-zero (its ``std`` is)."""
        return any(self.std)

    def value(self, t: float) -> np.ndarray:
        """Value at ``t`` [s]."""
        std = np.asarray(self.std)
        if not std.any():
            return np.zeros(std.size)
        rng = np.random.default_rng([self.seed, int(round(t * 1e9))])
        return std * rng.standard_normal(std.size)


PROFILES = ('pulse', 'impulse', 'step', 'sine', 'noise')  # the fields of a DisturbanceSet
# The vector field of each profile: one value per axis (joint, or tip direction).
AXES_FIELD = {Pulse: 'amplitude', Impulse: 'area', Step: 'amplitude', Sine: 'amplitude',
              Noise: 'std'}


@dataclass(frozen=True)
class DisturbanceSet:
    """
    Sum of one profile of each kind; a profile with zero amplitude contributes nothing.

    Every active profile has ``size`` axes (one per joint, or per tip direction); the
    inactive ones are made zeros of that size (``sized`` gives the set another size).
    """

    pulse: Pulse = field(default_factory=Pulse)
    impulse: Impulse = field(default_factory=Impulse)
    step: Step = field(default_factory=Step)
    sine: Sine = field(default_factory=Sine)
    noise: Noise = field(default_factory=Noise)

    def __post_init__(self):
        # The active profiles say how many axes (most of them); the others follow.
        axes = {name: len(getattr(p, AXES_FIELD[type(p)])) for name, p in self._named()}
        active = [axes[name] for name, p in self._named() if p.active]
        size = Counter(active or axes.values()).most_common(1)[0][0]
        object.__setattr__(self, 'size', size)
        for name, profile in self._named():
            if axes[name] != size and profile.active:
                raise ConfigError(f'{name}.{AXES_FIELD[type(profile)]}: expected {size} '
                                  f'values like the other active profiles, got {axes[name]}')
            if axes[name] != size:
                object.__setattr__(self, name, replace(
                    profile, **{AXES_FIELD[type(profile)]: (0.0,) * size}))

    def _named(self):
        return [(name, getattr(self, name)) for name in PROFILES]

    def sized(self, size: int, section: str = '') -> 'DisturbanceSet':
        """
        Return this set for ``size`` axes: inactive profiles become zeros of that size.

        An active profile of another size is an error naming it (under ``section``).
        """
        profiles = {}
        for name, profile in self._named():
            key = AXES_FIELD[type(profile)]
            given = len(getattr(profile, key))
            if given != size and profile.active:
                raise ConfigError(f'{section}{name}.{key}: expected {size} values, got {given}')
            profiles[name] = profile if given == size else replace(profile, **{key: (0.0,) * size})
        return DisturbanceSet(**profiles)

    def value(self, t: float) -> np.ndarray:
        """Total value at ``t`` [s], shape (size,)."""
        total = np.zeros(self.size)
        for profile in self._active:  # the same sum as over all five: a zero adds nothing
            total = total + profile.value(t)
        return total

    @cached_property
    def _active(self) -> tuple:
        """Return the profiles that can be non-zero, in the order of the sum."""
        return tuple(p for p in (self.pulse, self.impulse, self.step, self.sine, self.noise)
                     if p.active)

    def shortest_width(self) -> float:
        """Shortest active feature width [s] (inf if none), to check against the period."""
        return min((p.width for p in (self.pulse, self.impulse) if p.active),
                   default=float('inf'))


@dataclass(frozen=True)
class DisturbanceConfig:
    """Joint-torque disturbance ``torque`` [N m] and extra tip force ``tip`` [N]."""

    torque: DisturbanceSet = field(default_factory=DisturbanceSet)
    tip: DisturbanceSet = field(default_factory=DisturbanceSet)

    def sample(self, t: float):
        """(tau_d, tip force) at ``t`` [s]: (n joints,) and (2,) or (3,) tip directions."""
        return self.torque.value(t), self.tip.value(t)
