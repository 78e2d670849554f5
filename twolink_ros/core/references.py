"""
Desired joint trajectories q_d(t), dq_d(t), ddq_d(t).

The paper's reference is q_d = 0.5 sin t on both joints (section 4). A quintic
point-to-point move and a sampled list of waypoints (as in a trajectory_msgs
JointTrajectory) are provided for work beyond the paper.
"""

from dataclasses import dataclass
from functools import cached_property
from typing import Any, Optional

import numpy as np

from twolink_ros.core.errors import ConfigError
from twolink_ros.core.validate import bounded, check_fields, finite, per_joint


@dataclass(frozen=True)
class ReferenceSample:
    """Desired position [rad], velocity [rad/s] and acceleration [rad/s^2], each (n,)."""

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray


@dataclass(frozen=True)
class SineReference:
    """
    q_d = offset + amplitude sin(frequency t + phase), per joint; frequency in rad/s.

    One value per joint in each field; a number is the same for every joint.
    """

    amplitude: tuple = (0.5, 0.5)
    frequency: tuple = (1.0, 1.0)
    phase: tuple = (0.0, 0.0)
    offset: tuple = (0.0, 0.0)

    def __post_init__(self):
        per_joint('reference', self, ('amplitude', 'frequency', 'phase', 'offset'))

    @property
    def n(self) -> int:
        """Return the number of joints."""
        return len(self.amplitude)

    @property
    def half_range(self) -> float:
        """Return the largest joint's (max - min) / 2 of q_d over all time [rad]."""
        return max(abs(a) for a, w in zip(self.amplitude, self.frequency) if w) if any(
            self.frequency) else 0.0

    def sample(self, t: float) -> ReferenceSample:
        """Sample the reference at time ``t`` [s]."""
        w, phase, offset, amp, amp_w, amp_w2 = self._arrays
        arg = w * t + phase
        sin = np.sin(arg)
        return ReferenceSample(q=offset + amp * sin, v=amp_w * np.cos(arg), a=amp_w2 * sin)

    @cached_property
    def _arrays(self) -> tuple:
        """frequency, phase, offset, amplitude and its products with the frequency."""
        amp, w = np.asarray(self.amplitude), np.asarray(self.frequency)
        return w, np.asarray(self.phase), np.asarray(self.offset), amp, amp * w, -amp * w ** 2


def _quintic(s: float):
    """Minimum-jerk blend 10s^3 - 15s^4 + 6s^5 and its first two derivatives in s."""
    s = min(max(s, 0.0), 1.0)
    return (s ** 3 * (10.0 - 15.0 * s + 6.0 * s ** 2),
            30.0 * s ** 2 * (1.0 - s) ** 2,
            60.0 * s * (1.0 - s) * (1.0 - 2.0 * s))


@dataclass(frozen=True)
class QuinticReference:
    """Rest-to-rest move from ``start`` to ``goal`` over ``duration`` s beginning at ``t0``."""

    start: tuple = (0.0, 0.0)
    goal: tuple = (0.5, 0.5)
    t0: float = 0.0
    duration: float = bounded(2.0, minimum=0.0, exclusive=True)

    def __post_init__(self):
        per_joint('reference', self, ('start', 'goal'))
        object.__setattr__(self, 't0', finite('reference.t0', self.t0))
        check_fields(self, 'reference.')

    @property
    def n(self) -> int:
        """Return the number of joints."""
        return len(self.start)

    @property
    def half_range(self) -> float:
        """Return the largest joint's (max - min) / 2 of q_d over all time [rad]."""
        return float(np.max(np.abs(np.subtract(self.goal, self.start)))) / 2.0

    def sample(self, t: float) -> ReferenceSample:
        """Sample at ``t`` [s]; holds ``start`` before the move and ``goal`` after it."""
        p, dp, ddp = _quintic((t - self.t0) / self.duration)
        if not 0.0 < (t - self.t0) < self.duration:
            dp = ddp = 0.0
        delta = np.asarray(self.goal) - np.asarray(self.start)
        return ReferenceSample(q=np.asarray(self.start) + p * delta,
                               v=dp * delta / self.duration,
                               a=ddp * delta / self.duration ** 2)


@dataclass(frozen=True, eq=False)
class WaypointReference:
    """
    Piecewise quintic through waypoints with times, positions and optional velocities.

    ``times`` [s] (T,), ``positions`` [rad] (T, n), ``velocities`` [rad/s] (T, n), each
    stored as an array. Each segment matches position and velocity at both ends and has
    zero acceleration there, as a trajectory_msgs JointTrajectory with positions and
    velocities asks. Velocities default to zero (stop at every waypoint).
    """

    times: Any = bounded(minimum=0.0)
    positions: Any
    velocities: Optional[Any] = None

    def __post_init__(self):
        times = np.asarray(self.times, dtype=float)
        positions = np.asarray(self.positions, dtype=float)
        velocities = self.velocities
        if times.ndim != 1 or times.size < 2:
            raise ConfigError('reference.times: need at least two waypoint times')
        if positions.ndim != 2 or positions.shape[0] != times.size or not positions.shape[1]:
            joints = positions.shape[1] if positions.ndim == 2 and positions.shape[1] else 'n'
            raise ConfigError(f'reference.positions: expected shape ({times.size}, {joints}), '
                              f'got {positions.shape}')
        velocities = (np.zeros_like(positions) if velocities is None
                      else np.asarray(velocities, dtype=float))
        if velocities.shape != positions.shape:
            raise ConfigError('reference.velocities: must match positions in shape')
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(positions))
                and np.all(np.isfinite(velocities))):
            raise ConfigError('reference: waypoints must be finite')
        if np.any(np.diff(times) <= 0.0):
            raise ConfigError('reference.times: must strictly increase')
        for name, value in (('times', times), ('positions', positions),
                            ('velocities', velocities)):
            object.__setattr__(self, name, value)
        check_fields(self, 'reference.')

    @property
    def n(self) -> int:
        """Return the number of joints."""
        return self.positions.shape[1]

    @property
    def half_range(self) -> float:
        """Return the largest joint's (max - min) / 2 of the waypoints [rad]."""
        return float(np.max(np.ptp(self.positions, axis=0))) / 2.0

    def sample(self, t: float) -> ReferenceSample:
        """Sample at ``t`` [s]; holds the first/last waypoint outside the time span."""
        if t <= self.times[0]:
            return ReferenceSample(self.positions[0].copy(), np.zeros(self.n), np.zeros(self.n))
        if t >= self.times[-1]:
            return ReferenceSample(self.positions[-1].copy(), np.zeros(self.n),
                                   np.zeros(self.n))
        i = int(np.searchsorted(self.times, t, side='right')) - 1
        T = self.times[i + 1] - self.times[i]
        s = (t - self.times[i]) / T
        p0, p1 = self.positions[i], self.positions[i + 1]
        v0, v1 = self.velocities[i] * T, self.velocities[i + 1] * T
        # Quintic Hermite basis with zero end accelerations, in normalized time s.
        h = np.array([1 - 10 * s**3 + 15 * s**4 - 6 * s**5, s - 6 * s**3 + 8 * s**4 - 3 * s**5,
                      -4 * s**3 + 7 * s**4 - 3 * s**5, 10 * s**3 - 15 * s**4 + 6 * s**5])
        dh = np.array([-30 * s**2 + 60 * s**3 - 30 * s**4, 1 - 18 * s**2 + 32 * s**3 - 15 * s**4,
                       -12 * s**2 + 28 * s**3 - 15 * s**4, 30 * s**2 - 60 * s**3 + 30 * s**4])
        ddh = np.array([-60 * s + 180 * s**2 - 120 * s**3, -36 * s + 96 * s**2 - 60 * s**3,
                        -24 * s + 84 * s**2 - 60 * s**3, 60 * s - 180 * s**2 + 120 * s**3])
        basis = np.stack([p0, v0, v1, p1])
        return ReferenceSample(q=h @ basis, v=(dh @ basis) / T, a=(ddh @ basis) / T ** 2)
