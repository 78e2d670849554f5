"""
What a real arm adds to the simulated one, each off by default (docs/ENGINES.md).

- ``ArmPhysics``: rotor inertia (armature), Stribeck friction, a tip payload: properties
  of the arm that the controller's model (the nominal URDF) does not have. The MuJoCo
  engine simulates them (``engine.MujocoPlant``); the RK4 plant is the package's own
  model and refuses them.
- ``Sensor``: what the joint_states carry instead of the true state: encoder
  quantisation, position noise (seeded), velocity by filtered finite differences.
- ``Actuator``: what the arm applies instead of the command: a latency of whole control
  periods, a first-order torque lag, a torque rate limit.

``Sensor`` and ``Actuator`` are small pure stages with their own state, stepped once per
control period in step order; ``StagedPlant`` puts them around any plant, so the one
closed loop of ``simulation.closed_loop`` and the plant node run them alike (a lockstep
graph still equals the offline run).
"""

from dataclasses import dataclass
import math
from typing import Optional

import numpy as np

from twolink_ros.core.errors import ConfigError
from twolink_ros.core.model import Friction
from twolink_ros.core.validate import bounded, bounds_of, check_fields, field_name, vector
import yaml

VELOCITY_SOURCES = ('true', 'finite_difference')


def per_joint(name: str, values, n: int) -> tuple:
    """Return ``values`` (one for every joint, or one per joint; checked) as ``n`` floats."""
    values = vector(name, values, size=None)
    if len(values) == 1:
        return values * n
    if len(values) != n:
        raise ConfigError(f'{name}: expected 1 or {n} values (one per joint), got '
                          f'{len(values)}')
    return values


@dataclass(frozen=True)
class ArmPhysics:
    """
    Rotor inertia, Stribeck friction and a payload; the nominal arm when all are 0.

    ``armature`` [kg m^2] per joint: reflected rotor inertia, added to B(q)'s diagonal.
    ``static_friction`` F_st [N m] per joint (0: none) with ``stribeck_velocity`` v_s
    [rad/s]: the Coulomb term becomes (F_s + (F_st - F_s) exp(-(dq / v_s)^2)) sgn(dq).
    ``payload_mass`` [kg] at ``payload_com`` (x, y, z) [m] in the tip frame: a point
    mass fixed to the tip (MuJoCo needs an inertia: that of a solid sphere of
    ``PAYLOAD_RADIUS``). A single value of a per-joint entry is every joint's.
    """

    armature: tuple = bounded((0.0,), minimum=0.0)
    static_friction: tuple = bounded((0.0,), minimum=0.0, name='friction.static')
    stribeck_velocity: float = bounded(0.01, minimum=0.0, exclusive=True,
                                       name='friction.stribeck_velocity')
    payload_mass: float = bounded(0.0, minimum=0.0, name='payload.mass')
    payload_com: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        for name in ('armature', 'static_friction'):
            object.__setattr__(self, name, vector(field_name(self, name), getattr(self, name),
                                                  size=None))
        object.__setattr__(self, 'payload_com', vector('payload.com', self.payload_com, 3))
        check_fields(self)

    @property
    def nominal(self) -> bool:
        """Tell whether nothing is added (the arm of the URDF as it is)."""
        return not (any(self.armature) or any(self.static_friction) or self.payload_mass)

    def sized(self, n: int, coulomb) -> 'ArmPhysics':
        """Return a copy with ``n`` values per joint, checked against ``coulomb`` F_s."""
        static = per_joint('friction.static', self.static_friction, n)
        for j, (fst, fs) in enumerate(zip(static, coulomb)):
            if fst and fst < fs:
                raise ConfigError(f'friction.static[{j}]: {fst} N m is below the Coulomb '
                                  f'friction {fs} N m (0 = no Stribeck effect)')
        return ArmPhysics(per_joint('armature', self.armature, n), static,
                          self.stribeck_velocity, self.payload_mass, self.payload_com)


PAYLOAD_RADIUS = 0.02  # [m]: the payload's inertia, 2/5 m r^2 about each axis


@dataclass(frozen=True)
class ArmData:
    """
    Published per-joint data of an arm (a config/arm_data file), in its joints' order.

    ``armature`` [kg m^2] per joint; ``viscous`` [N m s/rad] and ``coulomb`` [N m] per
    joint, or None when the file publishes no friction (``friction: null``).
    """

    joints: tuple
    armature: tuple
    viscous: Optional[tuple]
    coulomb: Optional[tuple]


def load_arm_data(path, name: str = 'arm_data') -> ArmData:
    """
    Read a config/arm_data file (a path or a package:// URL); ConfigError naming ``name``.

    The armature and the linear friction model (``friction.viscous``, ``.coulomb``) are
    what a plant takes from it; the file's other entries (the Panda's sigmoid model and
    constant offset) have no plant term and are not read.
    """
    # Imported here: urdf_model needs Pinocchio, which the paper arm does not.
    from twolink_ros.core.urdf_model import resolve_urdf
    file = resolve_urdf(path)  # a package:// URL as for a URDF
    try:
        data = yaml.safe_load(file.read_text())
    except OSError as err:
        raise ConfigError(f'{name}: cannot read {path!r} ({err.strerror or err})') from None
    except yaml.YAMLError as err:
        raise ConfigError(f'{name}: {path!r} is not YAML ({" ".join(str(err).split())})') \
            from None
    if not isinstance(data, dict) or 'joints' not in data or 'armature' not in data:
        raise ConfigError(f'{name}: {path!r} is no arm data file (it needs joints and '
                          'armature, as config/arm_data/*.yaml)')
    joints = tuple(str(j) for j in data['joints'])
    n = len(joints)
    armature = vector(f'{name} armature', data['armature'], size=n,
                      check=bounds_of(ArmPhysics, 'armature').check_finite)
    friction = data.get('friction')
    if friction is None:
        return ArmData(joints, armature, None, None)
    if not isinstance(friction, dict):
        raise ConfigError(f'{name}: {path!r}: friction must be a mapping or null')
    viscous, coulomb = (vector(f'{name} friction.{k}', friction.get(k), size=n,
                               check=bounds_of(Friction, k).check_finite)
                        for k in ('viscous', 'coulomb'))
    return ArmData(joints, armature, viscous, coulomb)


def dry_friction(v, coulomb, static, stribeck_velocity: float) -> np.ndarray:
    """
    Return the dry friction torque [N m], (n,): F_s sgn(dq), with a Stribeck peak.

    (F_s + (F_st - F_s) exp(-(dq / v_s)^2)) sgn(dq) where F_st > 0, else F_s sgn(dq);
    ``v`` [rad/s], ``coulomb`` F_s and ``static`` F_st [N m] per joint, v_s [rad/s].
    """
    v = np.asarray(v, float)
    coulomb, static = np.asarray(coulomb, float), np.asarray(static, float)
    peak = np.where(static > 0.0, static - coulomb, 0.0)
    return (coulomb + peak * np.exp(-(v / stribeck_velocity) ** 2)) * np.sign(v)


@dataclass(frozen=True)
class Sensor:
    """
    The joint sensor: what joint_states carry. Off (the true state) by default.

    ``counts_per_revolution``: encoder resolution (0: none); positions are whole counts of
    2 pi / counts [rad]. ``position_noise`` [rad]: standard deviation of a Gaussian
    reading noise, drawn from ``seed``, added before the quantisation. ``velocity``:
    ``true`` (the plant's) or ``finite_difference`` of the measured positions over the
    period, low-passed (first order) at ``velocity_cutoff`` [Hz] (0: unfiltered), as a
    driver without a velocity sensor gives it.
    """

    counts_per_revolution: int = bounded(0, minimum=0)
    position_noise: float = bounded(0.0, minimum=0.0)
    velocity: str = bounded('true', choices=VELOCITY_SOURCES)
    velocity_cutoff: float = bounded(0.0, minimum=0.0)
    seed: int = bounded(0, minimum=0)

    def __post_init__(self):
        check_fields(self, 'sensor.')

    @property
    def active(self) -> bool:
        """Tell whether the measurement differs from the true state."""
        return bool(self.counts_per_revolution or self.position_noise
                    or self.velocity != 'true')


@dataclass(frozen=True)
class Actuator:
    """
    The joint actuator: what the arm applies of the command. Off (the command) by default.

    ``latency``: the command of step k is applied at step k + latency [control periods]
    (zero torque before the first arrives). ``bandwidth`` [Hz]: a first-order lag of the
    torque (0: none), its output sampled per period and held. ``rate_limit`` [N m/s]: the
    applied torque changes by at most this times the period per period (0: none).
    """

    latency: int = bounded(0, minimum=0, maximum=1000)
    bandwidth: float = bounded(0.0, minimum=0.0)
    rate_limit: float = bounded(0.0, minimum=0.0)

    def __post_init__(self):
        check_fields(self, 'actuator.')

    @property
    def active(self) -> bool:
        """Tell whether the applied torque differs from the command."""
        return bool(self.latency or self.bandwidth or self.rate_limit)


def lag_factor(cutoff: float, dt: float) -> float:
    """Return 1 - exp(-2 pi f dt): a first-order lag's step over ``dt`` [s] (f [Hz], 0: 1)."""
    return 1.0 if cutoff <= 0.0 else -math.expm1(-2.0 * math.pi * cutoff * dt)


class SensorStage:
    """``Sensor`` applied sample by sample: ``measure(q, v, dt)`` -> (q, v) measured."""

    def __init__(self, sensor: Sensor):
        self.sensor = sensor
        self._rng = np.random.default_rng(sensor.seed)
        counts = sensor.counts_per_revolution
        self._resolution = 2.0 * math.pi / counts if counts else 0.0
        self._last_q = None
        self._v = None

    def measure(self, q, v, dt: Optional[float]):
        """
        Return the measured (q, v) of the true ``q``, ``v`` (n,), ``dt`` [s] after the last.

        ``dt`` None: the first sample (the filtered velocity starts at the true one).
        """
        s = self.sensor
        qm = np.asarray(q, float)
        if s.position_noise:
            qm = qm + self._rng.normal(0.0, s.position_noise, qm.shape)
        if self._resolution:
            qm = np.round(qm / self._resolution) * self._resolution
        if s.velocity == 'true':
            vm = np.asarray(v, float)
        elif dt is None or self._last_q is None:
            vm = np.asarray(v, float).copy()
        elif dt <= 0.0:  # no time passed (a real-time tick at the same instant): hold
            vm = self._v
        else:
            raw = (qm - self._last_q) / dt
            vm = self._v + lag_factor(s.velocity_cutoff, dt) * (raw - self._v)
        self._last_q, self._v = qm, vm
        return qm, vm


class ActuatorStage:
    """``Actuator`` applied period by period: ``apply(tau, dt)`` -> the torque held."""

    def __init__(self, actuator: Actuator, n: int):
        self.actuator = actuator
        self._queue = [np.zeros(n)] * actuator.latency
        self._out = np.zeros(n)  # applied over the last period: none before the first

    def next_torque(self, tau, dt: float) -> np.ndarray:
        """Return what ``apply(tau, dt)`` would return, without changing the stage."""
        a = self.actuator
        target = self._queue[0] if self._queue else np.asarray(tau, float)
        out = self._out
        if a.bandwidth:
            target = out + lag_factor(a.bandwidth, dt) * (target - out)
        if a.rate_limit:
            most = a.rate_limit * dt
            target = out + np.clip(target - out, -most, most)
        return target

    def apply(self, tau, dt: float) -> np.ndarray:
        """Return the torque the arm applies over the next ``dt`` [s] for command ``tau``."""
        self._out = self.next_torque(tau, dt)
        self._queue.append(np.asarray(tau, float))
        self._queue.pop(0)
        return self._out


class StagedPlant:
    """
    A plant seen through a ``Sensor`` and driven through an ``Actuator``.

    ``q``, ``v`` and ``state_lists`` are the measured state (what the controller and
    joint_states get), ``true_q``, ``true_v`` the arm's; ``applied_torque`` what the arm
    applied over the last period. ``lumped_disturbance`` is the inner plant's.
    """

    def __init__(self, inner, sensor: Sensor, actuator: Actuator):
        self.inner = inner
        self.model = inner.model
        n = inner.q.size
        self._sensor = SensorStage(sensor)
        self._actuator = ActuatorStage(actuator, n)
        self.applied_torque = np.zeros(n)
        self._q, self._v = self._sensor.measure(inner.q, inner.v, None)

    @property
    def q(self) -> np.ndarray:
        """Measured joint positions [rad], (n,)."""
        return self._q.copy()

    @property
    def v(self) -> np.ndarray:
        """Measured joint velocities [rad/s], (n,)."""
        return self._v.copy()

    @property
    def true_q(self) -> np.ndarray:
        """Joint positions of the arm itself [rad], (n,)."""
        return self.inner.q

    @property
    def true_v(self) -> np.ndarray:
        """Joint velocities of the arm itself [rad/s], (n,)."""
        return self.inner.v

    def state_lists(self) -> tuple:
        """Return the measured (q, dq) as lists of floats (what a message carries)."""
        return self._q.tolist(), self._v.tolist()

    def lumped_disturbance(self, q, v, tau_d, tip_force, tau=None) -> np.ndarray:
        """Return the inner plant's phi at (q, v), (n,); ``tau`` the torque applied."""
        return self.inner.lumped_disturbance(q, v, tau_d, tip_force, tau)

    def _lumped_disturbance_series(self, q, v, tau_d, tip_force, tau=None) -> np.ndarray:
        return self.inner._lumped_disturbance_series(q, v, tau_d, tip_force, tau)

    def step(self, t: float, dt: float, tau, tau_d=None, tip_force=None) -> None:
        """Apply ``tau`` through the actuator for ``dt`` [s], then measure the new state."""
        self.applied_torque = self._actuator.apply(tau, dt)
        n = self.applied_torque.size
        # Absent inputs: no load, no extra tip force ((x, y) is every plant's planar form).
        self.inner.step(t, dt, self.applied_torque, np.zeros(n) if tau_d is None else tau_d,
                        np.zeros(2) if tip_force is None else tip_force)
        self._q, self._v = self._sensor.measure(self.inner.q, self.inner.v, dt)


def staged(plant, sensor: Sensor, actuator: Actuator):
    """Return ``plant`` through its sensor and actuator, or ``plant`` itself when both are off."""
    if not sensor.active and not actuator.active:
        return plant
    return StagedPlant(plant, sensor, actuator)


def true_state(plant) -> tuple:
    """Return the arm's (q, dq) of any plant: behind a ``StagedPlant``, not the measured."""
    if isinstance(plant, StagedPlant):
        return plant.true_q, plant.true_v
    return plant.q, plant.v


def next_applied_torque(plant, command, dt: float) -> np.ndarray:
    """Return the torque ``plant`` will apply over its next ``dt`` [s] for ``command``."""
    return (plant._actuator.next_torque(command, dt) if isinstance(plant, StagedPlant)
            else np.asarray(command, float))


def applied_torque(plant, command) -> np.ndarray:
    """Return the torque ``plant`` applied over its last step, given the ``command``."""
    return plant.applied_torque if isinstance(plant, StagedPlant) else command
