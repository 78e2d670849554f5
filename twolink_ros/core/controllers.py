"""
ABSMC, eq. (44)-(56), and baseline controllers on one interface.

Every controller is a sampled-data law: ``update(t, q, v, ref)`` is called once per
control instant with the measured state and the reference, returns the torque to hold
until the next instant, and advances its own state (ABSMC's phi_hat) from the previous
instant to ``t`` with the actual elapsed time -- never a nominal period.

Each controller carries its own ``TwoLinkModel``, which may differ from the plant's
(mass error). ``gravity_compensation=False`` drops g(q) from the law for drivers that
compensate gravity themselves. Every torque is saturated at ``torque_limit`` before it
leaves the controller; ABSMC then freezes its adaptation (conditional integration) so
phi_hat cannot wind up while the actuator is saturated.
"""

from dataclasses import dataclass, field, replace

import numpy as np

from twolink_ros.core.errors import ConfigError, InputError
from twolink_ros.core.model import ArmParameters, TwoLinkModel
from twolink_ros.core.references import ReferenceSample
from twolink_ros.core.validate import positive, vector

# Effort limits of urdf/twolink.urdf [N m] (a test keeps the two in agreement).
URDF_EFFORT_LIMITS = (10.0, 5.0)


def _positive_vector(name, value):
    return vector(name, value, check=positive)


@dataclass(frozen=True)
class AbsmcGains:
    """
    Gains of eq. (46), (47), (50), (54): diagonal lambda, k1, h and scalar k2 > 0.

    ``phi_hat_limit`` [N m] bounds each component of the estimate by projection, so it
    cannot wind up while the torque saturates or a joint stalls.
    """

    lam: tuple = (5.0, 5.0)
    k1: tuple = (50.0, 50.0)
    h: tuple = (3.0, 3.0)
    k2: float = 10.0
    phi_hat_limit: float = 2.0

    def __post_init__(self):
        for name in ('lam', 'k1', 'h'):
            object.__setattr__(self, name, _positive_vector(f'absmc.{name}', getattr(self, name)))
        object.__setattr__(self, 'k2', positive('absmc.k2', self.k2))
        object.__setattr__(self, 'phi_hat_limit',
                           positive('absmc.phi_hat_limit', self.phi_hat_limit))
        eig = np.linalg.eigvalsh(self.lyapunov_matrix())
        if eig.min() <= 0.0:
            raise ConfigError('absmc gains: M of eq. (56) must be positive definite '
                              f'(lam={self.lam}, k1={self.k1}, h={self.h}); '
                              f'smallest eigenvalue {eig.min():.4g}')

    def lyapunov_matrix(self) -> np.ndarray:
        """M = [[k1 + lam^T h lam, h lam - I/2], [h lam - I/2, h]] of eq. (56), (4, 4)."""
        lam, k1, h = (np.diag(x) for x in (self.lam, self.k1, self.h))
        off = h @ lam - 0.5 * np.eye(2)
        return np.block([[k1 + lam.T @ h @ lam, off], [off, h]])


@dataclass(frozen=True)
class ComputedTorqueGains:
    """tau = B (ddq_d - kd de - kp e) + C dq + g."""

    kp: tuple = (100.0, 100.0)
    kd: tuple = (20.0, 20.0)

    def __post_init__(self):
        object.__setattr__(self, 'kp', _positive_vector('computed_torque.kp', self.kp))
        object.__setattr__(self, 'kd', _positive_vector('computed_torque.kd', self.kd))


@dataclass(frozen=True)
class SmcGains:
    """
    Boundary-layer SMC gains.

    s = de + lam e, tau = B (ddq_d - lam de - k sat(s / boundary_layer)) + C dq + g.
    """

    lam: tuple = (5.0, 5.0)
    k: tuple = (15.0, 15.0)
    boundary_layer: tuple = (0.05, 0.05)

    def __post_init__(self):
        object.__setattr__(self, 'lam', _positive_vector('smc.lam', self.lam))
        object.__setattr__(self, 'k', _positive_vector('smc.k', self.k))
        object.__setattr__(self, 'boundary_layer',
                           _positive_vector('smc.boundary_layer', self.boundary_layer))


@dataclass(frozen=True)
class PdGravityGains:
    """tau = -kp e - kd de + g(q)."""

    kp: tuple = (30.0, 30.0)
    kd: tuple = (3.0, 3.0)

    def __post_init__(self):
        object.__setattr__(self, 'kp', _positive_vector('pd_gravity.kp', self.kp))
        object.__setattr__(self, 'kd', _positive_vector('pd_gravity.kd', self.kd))


GAINS = {'absmc': AbsmcGains, 'computed_torque': ComputedTorqueGains,
         'smc': SmcGains, 'pd_gravity': PdGravityGains}


@dataclass(frozen=True)
class ControllerConfig:
    """Which law runs, its gains, and the controller's own model of the arm."""

    kind: str = 'absmc'
    absmc: AbsmcGains = field(default_factory=AbsmcGains)
    computed_torque: ComputedTorqueGains = field(default_factory=ComputedTorqueGains)
    smc: SmcGains = field(default_factory=SmcGains)
    pd_gravity: PdGravityGains = field(default_factory=PdGravityGains)
    model: ArmParameters = field(default_factory=ArmParameters)
    gravity_compensation: bool = True
    torque_limit: tuple = URDF_EFFORT_LIMITS

    def __post_init__(self):
        object.__setattr__(self, 'torque_limit',
                           vector('torque_limit', self.torque_limit, check=positive))
        if self.kind not in GAINS:
            raise ConfigError(f'controller.type: must be one of {sorted(GAINS)}, '
                              f'got {self.kind!r}')

    @property
    def gains(self):
        """Gains of the selected law."""
        return getattr(self, self.kind)


@dataclass(frozen=True)
class ControlOutput:
    """
    One control step: torque and the internal signals plotted by the paper, each (2,).

    ``tau`` is already saturated; ``saturated`` flags the joints where the law asked for
    more than the limit.
    """

    tau: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    s: np.ndarray
    phi_hat: np.ndarray
    saturated: np.ndarray = field(default_factory=lambda: np.zeros(2, dtype=bool))


def _check_inputs(q, v, ref: ReferenceSample):
    for name, x in (('q', q), ('dq', v), ('q_d', ref.q), ('dq_d', ref.v), ('ddq_d', ref.a)):
        x = np.asarray(x)
        if x.shape != (2,):
            raise InputError(f'{name}: expected 2 values, got shape {x.shape}')
        if not np.all(np.isfinite(x)):
            raise InputError(f'{name}: non-finite value {x.tolist()}')


class Controller:
    """Common shape of every law; subclasses implement ``_law``."""

    name = 'controller'

    def __init__(self, gains, model: ArmParameters = ArmParameters(),
                 gravity_compensation: bool = True, torque_limit=URDF_EFFORT_LIMITS):
        self.gains = gains
        self.model = TwoLinkModel(model)
        self.gravity_compensation = gravity_compensation
        self.torque_limit = np.asarray(vector('torque_limit', torque_limit, check=positive))
        self.reset()

    def reset(self) -> None:
        """Forget all controller state."""
        self._last_t = None

    def set_gains(self, gains) -> None:
        """Swap in new, already validated gains; state is kept (bumpless for phi_hat)."""
        if not isinstance(gains, type(self.gains)):
            raise ConfigError(f'{self.name}: expected {type(self.gains).__name__}')
        self.gains = gains

    def gravity(self, q) -> np.ndarray:
        """Model gravity, or zero when the driver compensates gravity itself."""
        return self.model.gravity(q) if self.gravity_compensation else np.zeros(2)

    def update(self, t: float, q, v, ref: ReferenceSample) -> ControlOutput:
        """
        Control torque at time ``t`` [s] from state (q, v) and reference ``ref``.

        Raises InputError on malformed or non-finite inputs or time going backwards;
        the controller's state is then unchanged.
        """
        _check_inputs(q, v, ref)
        if self._last_t is not None and t < self._last_t:
            raise InputError(f'time went backwards: {t} < {self._last_t}')
        dt = 0.0 if self._last_t is None else t - self._last_t
        out = self._law(dt, np.asarray(q, float), np.asarray(v, float), ref)
        self._last_t = t
        saturated = np.abs(out.tau) > self.torque_limit
        self._after_saturation(saturated)
        return replace(out, tau=np.clip(out.tau, -self.torque_limit, self.torque_limit),
                       saturated=saturated)

    def _law(self, dt, q, v, ref) -> ControlOutput:
        raise NotImplementedError

    def _after_saturation(self, saturated: np.ndarray) -> None:
        """Let laws with state keep it from winding up while saturated."""


class Absmc(Controller):
    """
    Adaptive backstepping sliding-mode control, eq. (44)-(54).

    e1 = q - q_d, e2 = de1 + k1 e1, s = lam e1 + e2. The torque makes ds/dt = -h s for
    the controller's model with phi replaced by phi_hat:
        tau = B (ddq_d - (k1 + lam) de1 - h s) + C dq + g + phi_hat
    and the adaptive law (54), dphi_hat/dt = -(1/k2) B^-T s, is integrated as the
    controller's state (forward Euler over the sampled interval, then projected onto
    |phi_hat_i| <= phi_hat_limit).
    """

    name = 'absmc'

    def reset(self) -> None:
        """Zero the estimate and forget the last adaptation rate."""
        super().reset()
        self.phi_hat = np.zeros(2)
        self._phi_rate = np.zeros(2)

    def _law(self, dt, q, v, ref) -> ControlOutput:
        g = self.gains
        lim = g.phi_hat_limit
        self.phi_hat = np.clip(self.phi_hat + dt * self._phi_rate, -lim, lim)
        lam, k1, h = np.asarray(g.lam), np.asarray(g.k1), np.asarray(g.h)
        e1 = q - ref.q
        de1 = v - ref.v
        e2 = de1 + k1 * e1
        s = lam * e1 + e2
        B = self.model.inertia(q)
        a_cmd = ref.a - (k1 + lam) * de1 - h * s
        tau = B @ a_cmd + self.model.coriolis_torque(q, v) + self.gravity(q) + self.phi_hat
        self._phi_rate = -np.linalg.solve(B.T, s) / g.k2
        return ControlOutput(tau, e1, e2, s, self.phi_hat.copy())

    def _after_saturation(self, saturated: np.ndarray) -> None:
        # Conditional integration: no adaptation over a period whose torque is clipped.
        if saturated.any():
            self._phi_rate = np.zeros(2)


class ComputedTorque(Controller):
    """Computed torque (feedback linearisation with PD on the error)."""

    name = 'computed_torque'

    def _law(self, dt, q, v, ref) -> ControlOutput:
        kp, kd = np.asarray(self.gains.kp), np.asarray(self.gains.kd)
        e, de = q - ref.q, v - ref.v
        a_cmd = ref.a - kd * de - kp * e
        tau = (self.model.inertia(q) @ a_cmd + self.model.coriolis_torque(q, v)
               + self.gravity(q))
        return ControlOutput(tau, e, de, de + (kp / kd) * e, np.zeros(2))


class BoundaryLayerSmc(Controller):
    """Sliding-mode control with a saturated switching term (boundary layer)."""

    name = 'smc'

    def _law(self, dt, q, v, ref) -> ControlOutput:
        lam, k = np.asarray(self.gains.lam), np.asarray(self.gains.k)
        e, de = q - ref.q, v - ref.v
        s = de + lam * e
        switching = k * np.clip(s / np.asarray(self.gains.boundary_layer), -1.0, 1.0)
        a_cmd = ref.a - lam * de - switching
        tau = (self.model.inertia(q) @ a_cmd + self.model.coriolis_torque(q, v)
               + self.gravity(q))
        return ControlOutput(tau, e, de, s, np.zeros(2))


class PdGravity(Controller):
    """PD on the joint error plus model gravity."""

    name = 'pd_gravity'

    def _law(self, dt, q, v, ref) -> ControlOutput:
        kp, kd = np.asarray(self.gains.kp), np.asarray(self.gains.kd)
        e, de = q - ref.q, v - ref.v
        tau = -kp * e - kd * de + self.gravity(q)
        return ControlOutput(tau, e, de, de + (kp / kd) * e, np.zeros(2))


CONTROLLERS = {cls.name: cls for cls in (Absmc, ComputedTorque, BoundaryLayerSmc, PdGravity)}


def make_controller(config: ControllerConfig) -> Controller:
    """Build the controller ``config.kind`` with its gains and model."""
    return CONTROLLERS[config.kind](config.gains, config.model, config.gravity_compensation,
                                    config.torque_limit)
