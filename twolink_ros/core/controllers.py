"""
ABSMC, eq. (44)-(56), and baseline controllers on one interface, from one registry.

Every controller is a sampled-data law: ``update(t, q, v, ref)`` is called once per
control instant with the measured state and the reference, returns the torque to hold
until the next instant, and advances its own state (ABSMC's phi_hat) from the previous
instant to ``t`` with the actual elapsed time -- never a nominal period.

Each controller carries its own ``TwoLinkModel``, which may differ from the plant's
(mass error). ``gravity_compensation=False`` drops g(q) from the law for drivers that
compensate gravity themselves. Every torque is saturated at ``torque_limit`` before it
leaves the controller; ABSMC then freezes its adaptation (conditional integration) so
phi_hat cannot wind up while the actuator is saturated.

Each law is written once, as a pure function over explicit state (``LAWS``: name ->
law, gains dataclass, parameter descriptions). ``control_step`` is the one sampled step
around it -- integrate the law's state by forward Euler over the elapsed interval,
project, evaluate, saturate, freeze the state's rate while saturated -- and runs on
Python floats for one arm (``Controller.update``) and on lane arrays for a batch
(``batch.simulate_batch``). Adding a controller is one ``Law`` entry with its gains.
"""

from dataclasses import dataclass, field, make_dataclass
import math
from typing import Callable, Optional

import numpy as np

from twolink_ros.core.errors import ConfigError, InputError
from twolink_ros.core.model import (ArmParameters, FloatOps, inertia_groups,
                                    rigid_body_terms, TwoLinkModel)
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


@dataclass(frozen=True)
class StsmcGains:
    """
    Super-twisting sliding-mode gains (Levant's second-order sliding mode).

    s = de + lam e; v = -alpha |s|^(1/2) sgn(s) + z, dz/dt = -beta sgn(s);
    tau = B (ddq_d - lam de + v) + C dq + g. The switching is integrated (z), so the
    torque is continuous; z converges to B^-1 phi (reported as phi_hat = B z).
    """

    lam: tuple = (5.0, 5.0)
    alpha: tuple = (15.0, 15.0)
    beta: tuple = (200.0, 200.0)

    def __post_init__(self):
        for name in ('lam', 'alpha', 'beta'):
            object.__setattr__(self, name, _positive_vector(f'stsmc.{name}', getattr(self, name)))


# -- the laws: pure functions of (gains k, law state xc, errors, model terms, ops) ---------
#
# ``k`` is the law's ``constants(gains)`` (floats, or lane arrays in a batch), ``xc`` its
# state (a tuple), e = q - q_d, de = dq - dq_d, ad = ddq_d, ``terms`` the controller
# model's ``rigid_body_terms`` at (q, dq). Each returns
# (tau1, tau2, x1, x2, s1, s2, phi_hat1, phi_hat2, d xc/dt) with tau not yet saturated
# (x is the second error signal the paper plots: e2 of ABSMC, de of the others).


def _absmc_constants(g, k2=None) -> tuple:
    return (*g.lam, *g.k1, *g.h, float(g.k2) if k2 is None else k2, float(g.phi_hat_limit))


def absmc_law(k, xc, e1, e2, de1, de2, ad1, ad2, terms, ops) -> tuple:
    """
    ABSMC, eq. (44)-(54); state xc = phi_hat.

    e2 = de1 + k1 e1, s = lam e1 + e2,
    tau = B (ddq_d - (k1 + lam) de1 - h s) + C dq + g + phi_hat,
    dphi_hat/dt = -(1/k2) B^-T s (54), B^-T s by the closed-form 2x2 solve (B symmetric).
    """
    lam1, lam2, k11, k12, h1, h2, k2, _ = k
    p1, p2 = xc
    x1, x2 = de1 + k11 * e1, de2 + k12 * e2
    s1, s2 = lam1 * e1 + x1, lam2 * e2 + x2
    b11, b12, b22, cv1, cv2, g1, g2 = terms
    a1 = ad1 - (k11 + lam1) * de1 - h1 * s1
    a2 = ad2 - (k12 + lam2) * de2 - h2 * s2
    tau1 = (b11 * a1 + b12 * a2) + cv1 + g1 + p1
    tau2 = (b12 * a1 + b22 * a2) + cv2 + g2 + p2
    det = b11 * b22 - b12 * b12
    rate = (-((b22 * s1 - b12 * s2) / det) / k2, -((b11 * s2 - b12 * s1) / det) / k2)
    return tau1, tau2, x1, x2, s1, s2, p1, p2, rate


def absmc_project(k, xc, ops) -> tuple:
    """Project phi_hat onto |phi_hat_i| <= phi_hat_limit."""
    lim = k[7]
    return ops.clip(xc[0], -lim, lim), ops.clip(xc[1], -lim, lim)


def _pd_constants(g) -> tuple:
    kp, kd = g.kp, g.kd
    return (*kp, *kd, kp[0] / kd[0], kp[1] / kd[1])


def computed_torque_law(k, xc, e1, e2, de1, de2, ad1, ad2, terms, ops) -> tuple:
    """Apply computed torque: tau = B (ddq_d - kd de - kp e) + C dq + g, s = de + kp/kd e."""
    kp1, kp2, kd1, kd2, r1, r2 = k
    b11, b12, b22, cv1, cv2, g1, g2 = terms
    a1 = ad1 - kd1 * de1 - kp1 * e1
    a2 = ad2 - kd2 * de2 - kp2 * e2
    return ((b11 * a1 + b12 * a2) + cv1 + g1, (b12 * a1 + b22 * a2) + cv2 + g2,
            de1, de2, de1 + r1 * e1, de2 + r2 * e2, 0.0, 0.0, ())


def _smc_constants(g) -> tuple:
    return (*g.lam, *g.k, *g.boundary_layer)


def smc_law(k, xc, e1, e2, de1, de2, ad1, ad2, terms, ops) -> tuple:
    """Apply SMC: s = de + lam e, tau = B (ddq_d - lam de - k sat(s / w)) + C dq + g."""
    lam1, lam2, k1, k2, w1, w2 = k
    s1, s2 = de1 + lam1 * e1, de2 + lam2 * e2
    a1 = ad1 - lam1 * de1 - k1 * ops.clip(s1 / w1, -1.0, 1.0)
    a2 = ad2 - lam2 * de2 - k2 * ops.clip(s2 / w2, -1.0, 1.0)
    b11, b12, b22, cv1, cv2, g1, g2 = terms
    return ((b11 * a1 + b12 * a2) + cv1 + g1, (b12 * a1 + b22 * a2) + cv2 + g2,
            de1, de2, s1, s2, 0.0, 0.0, ())


def pd_gravity_law(k, xc, e1, e2, de1, de2, ad1, ad2, terms, ops) -> tuple:
    """Apply PD plus gravity: tau = -kp e - kd de + g(q), s = de + (kp / kd) e."""
    kp1, kp2, kd1, kd2, r1, r2 = k
    g1, g2 = terms[5], terms[6]
    return (-kp1 * e1 - kd1 * de1 + g1, -kp2 * e2 - kd2 * de2 + g2,
            de1, de2, de1 + r1 * e1, de2 + r2 * e2, 0.0, 0.0, ())


def _stsmc_constants(g) -> tuple:
    return (*g.lam, *g.alpha, *g.beta)


def stsmc_law(k, xc, e1, e2, de1, de2, ad1, ad2, terms, ops) -> tuple:
    """
    Super-twisting SMC; state xc = z, the integral of -beta sgn(s).

    s = de + lam e, v = -alpha |s|^(1/2) sgn(s) + z, dz/dt = -beta sgn(s),
    tau = B (ddq_d - lam de + v) + C dq + g; the reported phi_hat is B z.
    """
    lam1, lam2, al1, al2, be1, be2 = k
    z1, z2 = xc
    s1, s2 = de1 + lam1 * e1, de2 + lam2 * e2
    sg1, sg2 = ops.sign(s1), ops.sign(s2)
    a1 = ad1 - lam1 * de1 - al1 * abs(s1) ** 0.5 * sg1 + z1
    a2 = ad2 - lam2 * de2 - al2 * abs(s2) ** 0.5 * sg2 + z2
    b11, b12, b22, cv1, cv2, g1, g2 = terms
    return ((b11 * a1 + b12 * a2) + cv1 + g1, (b12 * a1 + b22 * a2) + cv2 + g2,
            de1, de2, s1, s2, b11 * z1 + b12 * z2, b12 * z1 + b22 * z2,
            (-be1 * sg1, -be2 * sg2))


@dataclass(frozen=True)
class Law:
    """
    One controller: its law, gains dataclass and parameter descriptions (one table).

    ``output`` is the law (see above); ``constants(gains)`` its gains as a flat tuple;
    ``state_size`` the length of its state (0: none), integrated by ``control_step``
    and then ``project``-ed; ``lane_gains`` the gains a batch lane may override
    (``constants`` takes them as keywords); ``params`` is (gain field, description)
    for the parameter schema (core/params.py) in the order of the gains dataclass.
    """

    name: str
    summary: str
    gains: type
    output: Callable
    constants: Callable
    params: tuple
    state_size: int = 0
    project: Optional[Callable] = None
    lane_gains: tuple = ()


LAWS = {law.name: law for law in (
    Law('absmc', 'adaptive backstepping sliding-mode control, eq. (44)-(54)', AbsmcGains,
        absmc_law, _absmc_constants,
        (('lam', 'sliding surface gain lambda, eq. (50)'),
         ('k1', 'backstepping gain k1, eq. (46)'),
         ('h', 'reaching gain h, eq. (47)'),
         ('k2', 'adaptation gain k2, eq. (53)-(54); dphi_hat/dt = -B^-T s / k2'),
         ('phi_hat_limit', 'projection bound on each phi_hat component [N m]')),
        state_size=2, project=absmc_project, lane_gains=('k2',)),
    Law('computed_torque', 'computed torque (feedback linearisation, PD on the error)',
        ComputedTorqueGains, computed_torque_law, _pd_constants,
        (('kp', 'proportional gain [1/s^2]'), ('kd', 'derivative gain [1/s]'))),
    Law('smc', 'sliding-mode control with a boundary layer', SmcGains, smc_law,
        _smc_constants,
        (('lam', 'sliding surface gain [1/s]'), ('k', 'switching gain [rad/s^2]'),
         ('boundary_layer', 'boundary layer [rad/s]'))),
    Law('pd_gravity', 'PD plus model gravity', PdGravityGains, pd_gravity_law, _pd_constants,
        (('kp', 'proportional gain [N m/rad]'), ('kd', 'derivative gain [N m s/rad]'))),
    Law('stsmc', 'super-twisting sliding-mode control', StsmcGains, stsmc_law,
        _stsmc_constants,
        (('lam', 'sliding surface gain [1/s]'),
         ('alpha', 'super-twisting gain on |s|^(1/2) sgn(s) [rad^(1/2)/s^(3/2)]'),
         ('beta', 'super-twisting integral gain on sgn(s) [rad/s^3]')),
        state_size=2),
)}

GAINS = {name: law.gains for name, law in LAWS.items()}


def describe_laws() -> str:
    """Return every law as 'name: summary', for help texts and the parameter reference."""
    return '; '.join(f'{name}: {law.summary}' for name, law in LAWS.items())


def control_step(law: Law, k, lims, xc, rate, dt, errors, terms, ops) -> tuple:
    """
    One sampled control step of ``law``, for one arm (floats) or a batch (lane arrays).

    The caller's rule for the law's state: ``xc`` advances by forward Euler over the
    elapsed ``dt`` with the ``rate`` of the previous step, then is projected; the law is
    evaluated; the torque saturated at ``lims``; and the new rate frozen at zero where a
    joint saturated (conditional integration, so the state cannot wind up).
    ``errors`` = (e1, e2, de1, de2, ad1, ad2). Returns
    (tau1, tau2, x1, x2, s1, s2, phi_hat1, phi_hat2, sat1, sat2, xc, rate).
    """
    if law.state_size:
        xc = tuple([x + dt * r for x, r in zip(xc, rate)])  # a list: cheaper than a generator
        if law.project is not None:
            xc = law.project(k, xc, ops)
    tau1, tau2, x1, x2, s1, s2, p1, p2, rate = law.output(k, xc, *errors, terms, ops)
    lim1, lim2 = lims
    sat1, sat2 = abs(tau1) > lim1, abs(tau2) > lim2
    if law.state_size:
        frozen = ops.either(sat1, sat2)
        rate = tuple([ops.where(frozen, 0.0, r) for r in rate])
    return (ops.clip(tau1, -lim1, lim1), ops.clip(tau2, -lim2, lim2), x1, x2, s1, s2, p1, p2,
            sat1, sat2, xc, rate)


def _config_post_init(self):
    object.__setattr__(self, 'torque_limit',
                       vector('torque_limit', self.torque_limit, check=positive))
    if self.kind not in LAWS:
        raise ConfigError(f'controller.type: must be one of {sorted(LAWS)}, '
                          f'got {self.kind!r}')


# Which law runs, its gains (one field per law of LAWS), and the controller's own model.
ControllerConfig = make_dataclass(
    'ControllerConfig',
    [('kind', str, field(default='absmc'))]
    + [(name, law.gains, field(default_factory=law.gains)) for name, law in LAWS.items()]
    + [('model', ArmParameters, field(default_factory=ArmParameters)),
       ('gravity_compensation', bool, field(default=True)),
       ('torque_limit', tuple, field(default=URDF_EFFORT_LIMITS))],
    frozen=True,
    namespace={'__post_init__': _config_post_init,
               'gains': property(lambda self: getattr(self, self.kind),
                                 doc='Gains of the selected law.'),
               '__doc__': 'Which law runs, its gains (one field per law), and the '
                          "controller's own model of the arm."})
ControllerConfig.__module__ = __name__  # for pickle and the docs: defined here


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
    saturated: np.ndarray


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


class Controller:
    """
    A law of ``LAWS`` as a sampled-data controller for one arm, on Python floats.

    Holds what the caller owns: the law's state ``state`` and its last ``rate``, the
    time of the last update, the gains, the controller's model and the torque limit.
    """

    law = None  # the Law of a subclass, or given to __init__

    def __init__(self, gains, model: ArmParameters = ArmParameters(),
                 gravity_compensation: bool = True, torque_limit=URDF_EFFORT_LIMITS,
                 law: Optional[Law] = None):
        if law is not None:
            self.law = law
        self.name = self.law.name
        self.gains = gains
        self.model = TwoLinkModel(model)
        self.gravity_compensation = gravity_compensation
        self.torque_limit = np.asarray(vector('torque_limit', torque_limit, check=positive))
        self.reset()

    def reset(self) -> None:
        """Forget all controller state."""
        self._last_t = None
        self.state = (0.0,) * self.law.state_size
        self.rate = (0.0,) * self.law.state_size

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
        (e1, e2, x1, x2, z1, z2, p1, p2, tau1, tau2, sat1,
         sat2) = self.step(t, *_pair('q', q), *_pair('dq', v), *_pair('q_d', ref.q),
                           *_pair('dq_d', ref.v), *_pair('ddq_d', ref.a))
        return ControlOutput(np.array([tau1, tau2]), np.array([e1, e2]), np.array([x1, x2]),
                             np.array([z1, z2]), np.array([p1, p2]), np.array([sat1, sat2]))

    def step(self, t: float, q1, q2, v1, v2, qd1, qd2, vd1, vd2, ad1, ad2) -> tuple:
        """
        ``update`` on Python floats the caller has checked finite (a node's hot path).

        Returns (e1_1, e1_2, e2_1, e2_2, s1, s2, phi_hat1, phi_hat2, tau1, tau2, sat1,
        sat2): the signals in the order of ``names.STATE_FIELDS``, then the saturation
        flags. Raises InputError if time goes backwards (the state is then unchanged).
        """
        last = self._last_t
        if last is not None and t < last:
            raise InputError(f'time went backwards: {t} < {last}')
        dt = 0.0 if last is None else t - last
        groups, lims, k = self._constants()
        s1, _, s2, c2, s12, _ = FloatOps.trig(q1, q2)
        terms = rigid_body_terms(groups, s1, s2, c2, s12, v1, v2)
        e1, e2 = q1 - qd1, q2 - qd2
        (tau1, tau2, x1, x2, z1, z2, p1, p2, sat1, sat2, self.state,
         self.rate) = control_step(self.law, k, lims, self.state, self.rate, dt,
                                   (e1, e2, v1 - vd1, v2 - vd2, ad1, ad2), terms, FloatOps)
        self._last_t = t
        return e1, e2, x1, x2, z1, z2, p1, p2, tau1, tau2, sat1, sat2

    def _constants(self) -> tuple:
        """
        Return (model groups, (lim1, lim2), gains as floats), cached.

        The groups are ``inertia_groups`` of the controller's model, gravity zero
        without compensation. The cache holds the objects it was built from, so
        replacing the model, gains or torque limit (``set_gains`` swaps the immutable
        gains) or switching gravity compensation refreshes it.
        """
        key, consts = self.__dict__.get('_fast_cache', ((None,) * 4, None))
        if (key[0] is not self.model or key[1] is not self.gains
                or key[2] is not self.torque_limit or key[3] is not self.gravity_compensation):
            p = self.model.params
            groups = tuple(map(float, inertia_groups(
                p.m1, p.m2, p.l1, p.p1, p.p2, p.I1, p.I2,
                p.g if self.gravity_compensation else 0.0)))
            lims = tuple(np.asarray(self.torque_limit, float).tolist())
            consts = (groups, lims, self.law.constants(self.gains))
            self._fast_cache = ((self.model, self.gains, self.torque_limit,
                                 self.gravity_compensation), consts)
        return consts


class Absmc(Controller):
    """ABSMC, eq. (44)-(54): ``absmc_law``; its state is the estimate ``phi_hat``."""

    law = LAWS['absmc']

    @property
    def phi_hat(self) -> np.ndarray:
        """Return the estimate of the lumped disturbance [N m], (2,)."""
        return np.array(self.state)

    @phi_hat.setter
    def phi_hat(self, value) -> None:
        self.state = tuple(np.asarray(value, float).tolist())


class ComputedTorque(Controller):
    """Computed torque: ``computed_torque_law``."""

    law = LAWS['computed_torque']


class BoundaryLayerSmc(Controller):
    """Boundary-layer sliding-mode control: ``smc_law``."""

    law = LAWS['smc']


class PdGravity(Controller):
    """PD plus model gravity: ``pd_gravity_law``."""

    law = LAWS['pd_gravity']


CONTROLLERS = {cls.law.name: cls for cls in (Absmc, ComputedTorque, BoundaryLayerSmc,
                                             PdGravity)}


def make_controller(config) -> Controller:
    """Build the controller ``config.kind`` with its gains and model."""
    cls = CONTROLLERS.get(config.kind, Controller)
    return cls(config.gains, config.model, config.gravity_compensation, config.torque_limit,
               law=LAWS[config.kind])
