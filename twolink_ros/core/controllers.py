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

from dataclasses import dataclass, field
import math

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


def _pair(name: str, x) -> tuple:
    """Return input ``name`` as two Python floats; InputError unless shape (2,) and finite."""
    if type(x) is np.ndarray and x.shape == (2,) and x.dtype.char == 'd':
        a, b = x.tolist()
        if math.isfinite(a) and math.isfinite(b):
            return a, b
    x = np.asarray(x)
    if x.shape != (2,):
        raise InputError(f'{name}: expected 2 values, got shape {x.shape}')
    if not np.all(np.isfinite(x)):
        raise InputError(f'{name}: non-finite value {x.tolist()}')
    a, b = x.astype(float).tolist()
    return a, b


def _without_gravity(terms):
    """Wrap ``TwoLinkModel.terms_floats`` so that g(q) reads zero."""
    def terms_without_gravity(q1, q2, v1, v2):
        return terms(q1, q2, v1, v2)[:5] + (0.0, 0.0)
    return terms_without_gravity


class Controller:
    """
    Common shape of every law; subclasses implement ``_law`` and ``_gain_constants``.

    The laws run on Python floats (2-vectors written out per joint), which is several
    times cheaper per call than numpy on arrays of two; each class docstring gives the
    law in vector form.
    """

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

    def skip_interval(self) -> None:
        """
        Integrate nothing up to the next update; the law's state (phi_hat) is kept.

        For an interval whose command was not the law's: a gap in the input (safe
        commands), or a command the node ramped in (as over a saturated period).
        """
        self._last_t = None

    def set_gains(self, gains) -> None:
        """Swap in new, already validated gains; state is kept (bumpless for phi_hat)."""
        if not isinstance(gains, type(self.gains)):
            raise ConfigError(f'{self.name}: expected {type(self.gains).__name__}')
        self.gains = gains

    def update(self, t: float, q, v, ref: ReferenceSample) -> ControlOutput:
        """
        Control torque at time ``t`` [s] from state (q, v) and reference ``ref``.

        Raises InputError on malformed or non-finite inputs or time going backwards;
        the controller's state is then unchanged.
        """
        q1, q2 = _pair('q', q)
        v1, v2 = _pair('dq', v)
        qd1, qd2 = _pair('q_d', ref.q)
        vd1, vd2 = _pair('dq_d', ref.v)
        ad1, ad2 = _pair('ddq_d', ref.a)
        last = self._last_t
        if last is not None and t < last:
            raise InputError(f'time went backwards: {t} < {last}')
        dt = 0.0 if last is None else t - last
        terms, lim1, lim2, gains = self._constants()
        e1, e2 = q1 - qd1, q2 - qd2
        tau1, tau2, x1, x2, s1, s2, p1, p2 = self._law(
            gains, terms, dt, q1, q2, v1, v2, e1, e2, v1 - vd1, v2 - vd2, ad1, ad2)
        self._last_t = t
        sat1, sat2 = abs(tau1) > lim1, abs(tau2) > lim2
        self._after_saturation(sat1 or sat2)
        # min(max(x, -lim), lim) with x first keeps NaN, as np.clip does.
        return ControlOutput(np.array([min(max(tau1, -lim1), lim1), min(max(tau2, -lim2), lim2)]),
                             np.array([e1, e2]), np.array([x1, x2]), np.array([s1, s2]),
                             np.array([p1, p2]), np.array([sat1, sat2]))

    def _constants(self) -> tuple:
        """
        Return (terms, lim1, lim2, gains as floats), cached.

        ``terms(q1, q2, v1, v2)`` is the model's ``terms_floats`` (gravity zero without
        compensation). The cache holds the objects it was built from, so replacing the
        model, gains or torque limit (``set_gains`` swaps the immutable gains) or
        switching gravity compensation refreshes it.
        """
        key, consts = self.__dict__.get('_fast_cache', ((None,) * 4, None))
        if (key[0] is not self.model or key[1] is not self.gains
                or key[2] is not self.torque_limit or key[3] is not self.gravity_compensation):
            terms = self.model.terms_floats
            if not self.gravity_compensation:
                terms = _without_gravity(terms)
            lim1, lim2 = np.asarray(self.torque_limit, float).tolist()
            consts = (terms, lim1, lim2, self._gain_constants())
            self._fast_cache = ((self.model, self.gains, self.torque_limit,
                                 self.gravity_compensation), consts)
        return consts

    def _gain_constants(self) -> tuple:
        """Return the law's gains as a tuple of Python floats."""
        raise NotImplementedError

    def _law(self, k, terms, dt, q1, q2, v1, v2, e1, e2, de1, de2, ad1, ad2) -> tuple:
        """
        Return (tau, second error signal, s, phi_hat), each as two floats, unsaturated.

        ``k`` is ``_gain_constants()``, ``e = q - q_d``, ``de = dq - dq_d``, ``ad`` is
        ddq_d and ``dt`` the time since the previous instant.
        """
        raise NotImplementedError

    def _after_saturation(self, saturated: bool) -> None:
        """Let laws with state keep it from winding up while a joint is saturated."""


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
        self._phi_rate = (0.0, 0.0)

    def _gain_constants(self) -> tuple:
        g = self.gains
        return (*g.lam, *g.k1, *g.h, float(g.k2), float(g.phi_hat_limit))

    def _law(self, k, terms, dt, q1, q2, v1, v2, e1, e2, de1, de2, ad1, ad2) -> tuple:
        lam1, lam2, k11, k12, h1, h2, k2, lim = k
        r1, r2 = self._phi_rate
        p1, p2 = np.asarray(self.phi_hat, float).tolist()
        p1 = min(max(p1 + dt * r1, -lim), lim)
        p2 = min(max(p2 + dt * r2, -lim), lim)
        self.phi_hat = np.array([p1, p2])
        x1, x2 = de1 + k11 * e1, de2 + k12 * e2
        s1, s2 = lam1 * e1 + x1, lam2 * e2 + x2
        b11, b12, b22, cv1, cv2, g1, g2 = terms(q1, q2, v1, v2)
        a1 = ad1 - (k11 + lam1) * de1 - h1 * s1
        a2 = ad2 - (k12 + lam2) * de2 - h2 * s2
        tau1 = (b11 * a1 + b12 * a2) + cv1 + g1 + p1
        tau2 = (b12 * a1 + b22 * a2) + cv2 + g2 + p2
        # B^-T s by the closed-form 2x2 solve (B is symmetric), then -(1/k2).
        det = b11 * b22 - b12 * b12
        self._phi_rate = (-((b22 * s1 - b12 * s2) / det) / k2,
                          -((b11 * s2 - b12 * s1) / det) / k2)
        return tau1, tau2, x1, x2, s1, s2, p1, p2

    def _after_saturation(self, saturated: bool) -> None:
        # Conditional integration: no adaptation over a period whose torque is clipped.
        if saturated:
            self._phi_rate = (0.0, 0.0)


class ComputedTorque(Controller):
    """
    Computed torque (feedback linearisation with PD on the error).

    tau = B (ddq_d - kd de - kp e) + C dq + g; the reported s is de + (kp / kd) e.
    """

    name = 'computed_torque'

    def _gain_constants(self) -> tuple:
        kp, kd = self.gains.kp, self.gains.kd
        return (*kp, *kd, kp[0] / kd[0], kp[1] / kd[1])

    def _law(self, k, terms, dt, q1, q2, v1, v2, e1, e2, de1, de2, ad1, ad2) -> tuple:
        kp1, kp2, kd1, kd2, r1, r2 = k
        b11, b12, b22, cv1, cv2, g1, g2 = terms(q1, q2, v1, v2)
        a1 = ad1 - kd1 * de1 - kp1 * e1
        a2 = ad2 - kd2 * de2 - kp2 * e2
        return ((b11 * a1 + b12 * a2) + cv1 + g1, (b12 * a1 + b22 * a2) + cv2 + g2,
                de1, de2, de1 + r1 * e1, de2 + r2 * e2, 0.0, 0.0)


class BoundaryLayerSmc(Controller):
    """
    Sliding-mode control with a saturated switching term (boundary layer).

    s = de + lam e, tau = B (ddq_d - lam de - k sat(s / boundary_layer)) + C dq + g.
    """

    name = 'smc'

    def _gain_constants(self) -> tuple:
        g = self.gains
        return (*g.lam, *g.k, *g.boundary_layer)

    def _law(self, k, terms, dt, q1, q2, v1, v2, e1, e2, de1, de2, ad1, ad2) -> tuple:
        lam1, lam2, k1, k2, w1, w2 = k
        s1, s2 = de1 + lam1 * e1, de2 + lam2 * e2
        a1 = ad1 - lam1 * de1 - k1 * min(max(s1 / w1, -1.0), 1.0)
        a2 = ad2 - lam2 * de2 - k2 * min(max(s2 / w2, -1.0), 1.0)
        b11, b12, b22, cv1, cv2, g1, g2 = terms(q1, q2, v1, v2)
        return ((b11 * a1 + b12 * a2) + cv1 + g1, (b12 * a1 + b22 * a2) + cv2 + g2,
                de1, de2, s1, s2, 0.0, 0.0)


class PdGravity(Controller):
    """
    PD on the joint error plus model gravity.

    tau = -kp e - kd de + g(q); the reported s is de + (kp / kd) e.
    """

    name = 'pd_gravity'

    def _gain_constants(self) -> tuple:
        kp, kd = self.gains.kp, self.gains.kd
        return (*kp, *kd, kp[0] / kd[0], kp[1] / kd[1])

    def _law(self, k, terms, dt, q1, q2, v1, v2, e1, e2, de1, de2, ad1, ad2) -> tuple:
        kp1, kp2, kd1, kd2, r1, r2 = k
        g1, g2 = terms(q1, q2, v1, v2)[5:]
        return (-kp1 * e1 - kd1 * de1 + g1, -kp2 * e2 - kd2 * de2 + g2,
                de1, de2, de1 + r1 * e1, de2 + r2 * e2, 0.0, 0.0)


CONTROLLERS = {cls.name: cls for cls in (Absmc, ComputedTorque, BoundaryLayerSmc, PdGravity)}


def make_controller(config: ControllerConfig) -> Controller:
    """Build the controller ``config.kind`` with its gains and model."""
    return CONTROLLERS[config.kind](config.gains, config.model, config.gravity_compensation,
                                    config.torque_limit)
