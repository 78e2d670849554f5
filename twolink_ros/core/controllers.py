"""
ABSMC, eq. (44)-(56), and baseline controllers on one interface, from one registry.

Every controller is a sampled-data law: ``update(t, q, v, ref)`` is called once per
control instant with the measured state and the reference, returns the torque to hold
until the next instant, and advances its own state (ABSMC's phi_hat) from the previous
instant to ``t`` with the actual elapsed time -- never a nominal period.

Each controller carries its own model, which may differ from the plant's (mass error):
the paper's arm in closed form (``TwoLinkModel``), or any serial arm of n joints from
its URDF (``urdf_model.UrdfModel``), with one gain and one torque limit per joint.
``gravity_compensation=False`` drops g(q) from the law for drivers that compensate
gravity themselves. Every torque is saturated at ``torque_limit`` before it
leaves the controller; ABSMC then freezes its adaptation (conditional integration) so
phi_hat cannot wind up while the actuator is saturated.

Each law is written once, as a pure function over explicit state (``LAWS``: name ->
law, gains dataclass, parameter descriptions) returning a ``LawOutput``.
``control_step`` is the one sampled step around it -- integrate the law's state by
forward Euler over the elapsed interval, project, evaluate, saturate, freeze the state's
rate while saturated -- returning a ``ControlStep``; ``SampledLaw`` keeps the law's
state and last instant between steps. It runs on Python floats for one arm of any
number of joints (``Controller``: ``update`` offline, ``step`` in the controller node)
and on lane arrays for a batch (``batch.simulate_batch``). Adding a controller is one
``Law`` entry with its gains.
"""

import copy
from dataclasses import dataclass, field, fields, replace
import math
from typing import Any, Callable, Dict, NamedTuple, Optional

import numpy as np

from twolink_ros.core.errors import ConfigError, InputError
from twolink_ros.core.model import (ArmParameters, FloatOps, inertia_groups, InertiaGroups,
                                    rigid_body_rows, solve_2x2, TwoLinkModel, UrdfArm)
from twolink_ros.core.references import ReferenceSample
from twolink_ros.core.validate import bounded, bounds_of, check_fields, per_joint, vector

# Effort limits of urdf/twolink.urdf [N m] (a test keeps the two in agreement).
URDF_EFFORT_LIMITS = (10.0, 5.0)


def gain(default, description: str):
    """Return a gains dataclass field: its default, description (the parameter's) and > 0."""
    return bounded(default, description, minimum=0.0, exclusive=True)


@dataclass(frozen=True)
class AbsmcGains:
    """
    Gains of eq. (46), (47), (50), (54): diagonal lambda, k1, h and k2, each > 0.

    k2 is one value per joint (the diagonal of the adaptation gain); a number, or a list
    of one, is the same k2 for every joint. ``phi_hat_limit`` [N m] bounds each component
    of the estimate by projection, so it cannot wind up while the torque saturates or a
    joint stalls.
    """

    lam: tuple = gain((5.0, 5.0), 'sliding surface gain lambda, eq. (50)')
    k1: tuple = gain((50.0, 50.0), 'backstepping gain k1, eq. (46)')
    h: tuple = gain((3.0, 3.0), 'reaching gain h, eq. (47)')
    k2: tuple = gain((10.0,), 'adaptation gain k2 per joint (one value: every joint), '
                     'eq. (53)-(54); dphi_hat_i/dt = -(B^-T s)_i / k2_i')
    phi_hat_limit: float = gain(2.0, 'projection bound on each phi_hat component [N m]')

    def __post_init__(self):
        k2 = self.k2
        if np.isscalar(k2) or (hasattr(k2, '__len__') and len(k2) == 1):
            # One k2 for every joint: broadcast by per_joint, named without an index.
            object.__setattr__(self, 'k2', bounds_of(self, 'k2').check_finite(
                'absmc.k2', k2 if np.isscalar(k2) else list(k2)[0]))
        per_joint('absmc', self, ('lam', 'k1', 'h', 'k2'))
        check_fields(self, 'absmc.')
        eig = np.linalg.eigvalsh(self.lyapunov_matrix())
        if eig.min() <= 0.0:
            raise ConfigError('absmc gains: M of eq. (56) must be positive definite '
                              f'(lam={self.lam}, k1={self.k1}, h={self.h}); '
                              f'smallest eigenvalue {eig.min():.4g}')

    def lyapunov_matrix(self) -> np.ndarray:
        """M = [[k1 + lam^T h lam, h lam - I/2], [h lam - I/2, h]] of eq. (56), (2n, 2n)."""
        lam, k1, h = (np.diag(x) for x in (self.lam, self.k1, self.h))
        off = h @ lam - 0.5 * np.eye(len(self.lam))
        return np.block([[k1 + lam.T @ h @ lam, off], [off, h]])


@dataclass(frozen=True)
class ComputedTorqueGains:
    """tau = B (ddq_d - kd de - kp e) + C dq + g."""

    kp: tuple = gain((100.0, 100.0), 'proportional gain [1/s^2]')
    kd: tuple = gain((20.0, 20.0), 'derivative gain [1/s]')

    def __post_init__(self):
        per_joint('computed_torque', self, ('kp', 'kd'))
        check_fields(self, 'computed_torque.')


@dataclass(frozen=True)
class SmcGains:
    """
    Boundary-layer SMC gains.

    s = de + lam e, tau = B (ddq_d - lam de - k sat(s / boundary_layer)) + C dq + g.
    """

    lam: tuple = gain((5.0, 5.0), 'sliding surface gain [1/s]')
    k: tuple = gain((15.0, 15.0), 'switching gain [rad/s^2]')
    boundary_layer: tuple = gain((0.05, 0.05), 'boundary layer [rad/s]')

    def __post_init__(self):
        per_joint('smc', self, ('lam', 'k', 'boundary_layer'))
        check_fields(self, 'smc.')


@dataclass(frozen=True)
class PdGravityGains:
    """tau = -kp e - kd de + g(q)."""

    kp: tuple = gain((30.0, 30.0), 'proportional gain [N m/rad]')
    kd: tuple = gain((3.0, 3.0), 'derivative gain [N m s/rad]')

    def __post_init__(self):
        per_joint('pd_gravity', self, ('kp', 'kd'))
        check_fields(self, 'pd_gravity.')


@dataclass(frozen=True)
class StsmcGains:
    """
    Super-twisting sliding-mode gains (Levant's second-order sliding mode).

    s = de + lam e; v = -alpha |s|^(1/2) sgn(s) + z, dz/dt = -beta sgn(s);
    tau = B (ddq_d - lam de + v) + C dq + g. The switching is integrated (z), so the
    torque is continuous; z converges to B^-1 phi (reported as phi_hat = B z).
    """

    lam: tuple = gain((5.0, 5.0), 'sliding surface gain [1/s]')
    alpha: tuple = gain((15.0, 15.0), 'super-twisting gain on |s|^(1/2) sgn(s) '
                        '[rad^(1/2)/s^(3/2)]')
    beta: tuple = gain((200.0, 200.0), 'super-twisting integral gain on sgn(s) [rad/s^3]')

    def __post_init__(self):
        per_joint('stsmc', self, ('lam', 'alpha', 'beta'))
        check_fields(self, 'stsmc.')


# -- the laws: pure functions of (gains k, law state xc, errors, model terms, ops) ---------
#
# Every argument that varies per joint is a sequence over the n joints whose items are
# floats (one arm) or lane arrays (a batch): ``k`` is the law's ``constants(gains)``,
# ``xc`` its state, e = q - q_d, de = dq - dq_d, ad = ddq_d, ``terms`` = (B, C dq, g) of
# the controller's model at (q, dq), B as rows. Each returns a ``LawOutput`` with tau
# not yet saturated. Products with B go through ``matvec`` and ``solve_symmetric``,
# which on two joints are the closed forms the paper's arm always ran, B a + C dq + g
# through ``rigid_body_torque`` and g alone through ``model_gravity``. The lanes of an
# arm of a URDF give ``terms`` = (operator, None, None) instead: the operator's
# ``times(x)``, ``solve(s)``, ``torque(a)`` and ``gravity()`` are those four, by
# Pinocchio's algorithms over the lanes, without forming B (``batch._ArmTerms``).


class LawOutput(NamedTuple):
    """What a law gives at one instant, each a list over the joints (floats or lane arrays)."""

    tau: list         # torque [N m], not yet saturated
    e2: list          # the second error the paper plots: e2 of ABSMC, de of the others
    s: list           # sliding variable
    phi_hat: list     # estimate of the lumped disturbance [N m] (zeros for a law without)
    state_rate: list  # d xc/dt of the law's state (empty for a stateless law)


class ControlStep(NamedTuple):
    """
    One sampled control step (``control_step``), each a sequence over the joints.

    ``tau`` is saturated; ``saturated`` flags the joints where the law asked for more
    than the limit; ``state`` and ``rate`` are the law's state after the step and its
    rate for the next interval (tuples; empty for a stateless law).
    """

    tau: list
    e1: list
    e2: list
    s: list
    phi_hat: list
    saturated: list
    state: tuple
    rate: tuple


def matvec(rows, x) -> list:
    """Return B x for B given as rows, each sum taken left to right (two joints: unrolled)."""
    if hasattr(rows, 'times'):  # an operator of lanes (see above)
        return rows.times(x)
    if len(x) == 2:
        (b11, b12), (b21, b22) = rows
        x1, x2 = x
        return [b11 * x1 + b12 * x2, b21 * x1 + b22 * x2]
    out = []
    for row in rows:
        acc = row[0] * x[0]
        for j in range(1, len(x)):
            acc = acc + row[j] * x[j]
        out.append(acc)
    return out


def solve_symmetric(rows, s) -> list:
    """
    Return B^-1 s for a symmetric positive definite B given as rows.

    Two joints: the closed-form 2x2 solve (floats or lane arrays). More: LU by numpy,
    per lane for a batch.
    """
    if hasattr(rows, 'solve'):  # an operator of lanes (see above)
        return rows.solve(s)
    if len(s) == 2:
        (b11, b12), (_, b22) = rows
        return list(solve_2x2(b11, b12, b22, s[0], s[1]))
    b = np.array(rows, dtype=float)
    if b.ndim == 2:  # one arm: floats
        return np.linalg.solve(b, s).tolist()
    b = np.moveaxis(b, (0, 1), (-2, -1))  # lanes: (n, n, L) -> (L, n, n)
    x = np.linalg.solve(b, np.moveaxis(np.array(s, dtype=float), 0, -1)[..., None])[..., 0]
    return list(np.moveaxis(x, -1, 0))


def _absmc_constants(g) -> tuple:
    """Return (lam, k1, h, k2, phi_hat_limit)."""
    return g.lam, g.k1, g.h, g.k2, g.phi_hat_limit


def absmc_law(k, xc, e, de, ad, terms, ops) -> tuple:
    """
    ABSMC, eq. (44)-(54); state xc = phi_hat.

    e2 = de1 + k1 e1, s = lam e1 + e2,
    tau = B (ddq_d - (k1 + lam) de1 - h s) + C dq + g + phi_hat,
    dphi_hat/dt = -k2^-1 B^-T s (54), k2 diagonal (one per joint), B^-T s = B^-1 s
    (B symmetric).
    """
    lam, k1, h, k2, _ = k
    b = terms[0]
    x, s, a = [], [], []
    for e_i, de_i, ad_i, lam_i, k1_i, h_i in zip(e, de, ad, lam, k1, h):
        x_i = de_i + k1_i * e_i
        s_i = lam_i * e_i + x_i
        x.append(x_i)
        s.append(s_i)
        a.append(ad_i - (k1_i + lam_i) * de_i - h_i * s_i)
    tau = [t_i + p_i for t_i, p_i in zip(rigid_body_torque(terms, a), xc)]
    return LawOutput(tau, x, s, list(xc),
                     [-r / k2_i for r, k2_i in zip(solve_symmetric(b, s), k2)])


def absmc_project(k, xc, ops) -> list:
    """Project phi_hat onto |phi_hat_i| <= phi_hat_limit."""
    lim = k[4]
    return [ops.clip(p, -lim, lim) for p in xc]


def _pd_constants(g) -> tuple:
    return g.kp, g.kd, tuple(p / d for p, d in zip(g.kp, g.kd))


def rigid_body_torque(terms, a) -> list:
    """Return B a + C dq + g: the torque of every law that feeds back through the model."""
    b, cv, g = terms
    if cv is None:  # an operator of lanes (see above)
        return b.torque(a)
    return [ba + cv_i + g_i for ba, cv_i, g_i in zip(matvec(b, a), cv, g)]


def model_gravity(terms) -> list:
    """Return g(q) of ``terms``, per joint."""
    return terms[0].gravity() if terms[2] is None else terms[2]


def computed_torque_law(k, xc, e, de, ad, terms, ops) -> tuple:
    """Apply computed torque: tau = B (ddq_d - kd de - kp e) + C dq + g, s = de + kp/kd e."""
    kp, kd, ratio = k
    a = [ad_i - kd_i * de_i - kp_i * e_i for e_i, de_i, ad_i, kp_i, kd_i in zip(e, de, ad, kp, kd)]
    return LawOutput(rigid_body_torque(terms, a), list(de),
                     [de_i + r * e_i for e_i, de_i, r in zip(e, de, ratio)], [0.0] * len(e), [])


def _smc_constants(g) -> tuple:
    return g.lam, g.k, g.boundary_layer


def smc_law(k, xc, e, de, ad, terms, ops) -> tuple:
    """Apply SMC: s = de + lam e, tau = B (ddq_d - lam de - k sat(s / w)) + C dq + g."""
    lam, gain, width = k
    s = [de_i + lam_i * e_i for e_i, de_i, lam_i in zip(e, de, lam)]
    a = [ad_i - lam_i * de_i - k_i * ops.clip(s_i / w_i, -1.0, 1.0)
         for de_i, ad_i, s_i, lam_i, k_i, w_i in zip(de, ad, s, lam, gain, width)]
    return LawOutput(rigid_body_torque(terms, a), list(de), s, [0.0] * len(e), [])


def pd_gravity_law(k, xc, e, de, ad, terms, ops) -> tuple:
    """Apply PD plus gravity: tau = -kp e - kd de + g(q), s = de + (kp / kd) e."""
    kp, kd, ratio = k
    tau = [-kp_i * e_i - kd_i * de_i + g_i
           for e_i, de_i, kp_i, kd_i, g_i in zip(e, de, kp, kd, model_gravity(terms))]
    return LawOutput(tau, list(de), [de_i + r * e_i for e_i, de_i, r in zip(e, de, ratio)],
                     [0.0] * len(e), [])


def _stsmc_constants(g) -> tuple:
    return g.lam, g.alpha, g.beta


def stsmc_law(k, xc, e, de, ad, terms, ops) -> tuple:
    """
    Super-twisting SMC; state xc = z, the integral of -beta sgn(s).

    s = de + lam e, v = -alpha |s|^(1/2) sgn(s) + z, dz/dt = -beta sgn(s),
    tau = B (ddq_d - lam de + v) + C dq + g; the reported phi_hat is B z.
    """
    lam, alpha, beta = k
    s, a, rate = [], [], []
    for e_i, de_i, ad_i, z_i, lam_i, al_i, be_i in zip(e, de, ad, xc, lam, alpha, beta):
        s_i = de_i + lam_i * e_i
        sg = ops.sign(s_i)
        s.append(s_i)
        a.append(ad_i - lam_i * de_i - al_i * abs(s_i) ** 0.5 * sg + z_i)
        rate.append(-be_i * sg)
    b = terms[0]
    return LawOutput(rigid_body_torque(terms, a), list(de), s, matvec(b, xc), rate)


@dataclass(frozen=True)
class Law:
    """
    One controller: its law, gains dataclass and parameter descriptions (one table).

    ``output`` is the law (see above); ``constants(gains)`` its gains as a tuple,
    computed elementwise so that any gain may be lane arrays (``with_lane_gains``: a
    batch whose lanes vary it); ``stateful`` whether it keeps a state (one value per
    joint), integrated by ``control_step`` and then ``project``-ed. Each gain's
    description is its field's in the gains dataclass (``gain``).
    """

    name: str
    summary: str
    gains: type
    output: Callable
    constants: Callable
    stateful: bool = False
    project: Optional[Callable] = None

    def __post_init__(self):
        bare = [f.name for f in fields(self.gains) if 'description' not in f.metadata]
        if bare:  # the parameter schema and docs take each gain's description from here
            raise ValueError(f'{self.name}: gains {bare} need a description: declare them '
                             'with gain(default, description)')

    @property
    def params(self) -> tuple:
        """Return (gain field, description) of every gain, in the gains dataclass's order."""
        return tuple((f.name, f.metadata['description']) for f in fields(self.gains))


LAWS = {law.name: law for law in (
    Law('absmc', 'adaptive backstepping sliding-mode control, eq. (44)-(54)', AbsmcGains,
        absmc_law, _absmc_constants, stateful=True, project=absmc_project),
    Law('computed_torque', 'computed torque (feedback linearisation, PD on the error)',
        ComputedTorqueGains, computed_torque_law, _pd_constants),
    Law('smc', 'sliding-mode control with a boundary layer', SmcGains, smc_law,
        _smc_constants),
    Law('pd_gravity', 'PD plus model gravity', PdGravityGains, pd_gravity_law, _pd_constants),
    Law('stsmc', 'super-twisting sliding-mode control', StsmcGains, stsmc_law,
        _stsmc_constants, stateful=True),
)}

GAINS = {name: law.gains for name, law in LAWS.items()}


def describe_laws() -> str:
    """Return every law as 'name: summary', for help texts and the parameter reference."""
    return '; '.join(f'{name}: {law.summary}' for name, law in LAWS.items())


def control_step(law: Law, k, lims, xc, rate, dt, q, v, q_d, v_d, a_d, terms,
                 ops) -> ControlStep:
    """
    One sampled control step of ``law``, for one arm (floats) or a batch (lane arrays).

    The caller's rule for the law's state: ``xc`` advances by forward Euler over the
    elapsed ``dt`` with the ``rate`` of the previous step, then is projected; the law is
    evaluated on the errors e1 = q - q_d, de = dq - dq_d and ``a_d``; the torque
    saturated at ``lims``; and the new rate frozen at zero where a joint saturated
    (conditional integration, so the state cannot wind up). ``q``, ``v``, ``q_d``,
    ``v_d``, ``a_d`` are sequences over the joints; ``terms`` = (B rows, C dq, g).
    """
    e = [q_i - r for q_i, r in zip(q, q_d)]
    de = [v_i - r for v_i, r in zip(v, v_d)]
    if law.stateful:
        xc = [x + dt * r for x, r in zip(xc, rate)]
        xc = tuple(xc if law.project is None else law.project(k, xc, ops))
    out = law.output(k, xc, e, de, a_d, terms, ops)
    clip = ops.clip
    limited, saturated = [], []
    for tau_i, lim in zip(out.tau, lims):
        limited.append(clip(tau_i, -lim, lim))
        saturated.append(abs(tau_i) > lim)
    rate = ops.unless(ops.any_of(saturated), out.state_rate) if law.stateful else ()
    return ControlStep(limited, e, out.e2, out.s, out.phi_hat, saturated, xc, rate)


class SampledLaw:
    """
    A law of ``LAWS`` stepped at sampling instants: its state, rate and last instant.

    The one owner of the rule of ``control_step``'s state between calls, for one arm on
    floats (``Controller``) and for the lanes of a batch on arrays (``ops``). The law's
    state has one value per joint (of ``joints``) if the law keeps one.
    """

    def __init__(self, law: Law, joints: int, ops=FloatOps):
        self.law, self.joints, self.ops = law, joints, ops
        self.reset()

    def reset(self) -> None:
        """Forget all controller state."""
        self._last_t = None
        self.state = (0.0,) * (self.joints if self.law.stateful else 0)
        self.rate = self.state

    def skip_interval(self) -> None:
        """
        Integrate nothing up to the next update; the law's state (phi_hat) is kept.

        For an interval whose command was not the law's: a gap in the input (safe
        commands), or a command the node ramped in (as over a saturated period).
        """
        self._last_t = None

    def advance(self, t, q, v, q_d, v_d, a_d, terms, k, lims) -> ControlStep:
        """
        ``control_step`` at time ``t`` [s], elapsed time since the last call.

        Raises InputError if time goes backwards; the state is then unchanged.
        """
        last = self._last_t
        if last is not None and t < last:
            raise InputError(f'time went backwards: {t} < {last}')
        out = control_step(self.law, k, lims, self.state, self.rate,
                           0.0 if last is None else t - last, q, v, q_d, v_d, a_d, terms,
                           self.ops)
        self.state, self.rate = out.state, out.rate
        self._last_t = t
        return out


def gain_joints(gains) -> int:
    """Return the joints a law's gains are for: the one length of its per-joint vectors."""
    return next(len(value) for value in (getattr(gains, f.name) for f in fields(gains))
                if isinstance(value, tuple))


def with_lane_gains(gains, lanes: Dict[str, Any]):
    """
    Return ``gains`` with the gains ``lanes`` names replaced by lane values, unchecked.

    What ``Law.constants`` takes over a batch: a gain of one value per joint is a tuple
    of lane arrays (B,), one per joint; a gain of one value a lane array (B,). The gains
    of each lane are checked as that lane's own dataclass (``batch.Lanes.check_gains``);
    this copy skips the checks, which take numbers, not lane arrays.
    """
    out = copy.copy(gains)
    for name, value in lanes.items():
        object.__setattr__(out, name, value)
    return out


def default_gains() -> Dict[str, Any]:
    """Return every law's default gains, by the law's name in ``LAWS``."""
    return {name: law.gains() for name, law in LAWS.items()}


def law_of(gains) -> Law:
    """Return the law of ``LAWS`` whose gains dataclass ``gains`` is; ConfigError if none."""
    for law in LAWS.values():
        if type(gains) is law.gains:
            return law
    raise ConfigError(f'gains: {type(gains).__name__} are the gains of no law of '
                      f'{sorted(LAWS)}')


@dataclass(frozen=True)
class ControllerConfig:
    """
    Which law runs, every law's gains, and the controller's own model of the arm.

    ``law_gains`` holds the gains of each law of ``LAWS`` by name (a law left out keeps
    its defaults), so that another law can be picked for the same arm; ``gains`` are
    those of law ``kind``. The model is ``model`` (the paper arm's parameters) unless
    ``urdf_arm`` names an arm of a URDF.
    """

    kind: str = 'absmc'  # a law of LAWS, the registry (a law may join it at run time)
    law_gains: Dict[str, Any] = field(default_factory=default_gains)
    model: ArmParameters = field(default_factory=ArmParameters)
    gravity_compensation: bool = True
    torque_limit: tuple = bounded(URDF_EFFORT_LIMITS, minimum=0.0, exclusive=True)
    urdf_arm: Optional[UrdfArm] = None

    def __post_init__(self):
        if self.kind not in LAWS:
            raise ConfigError(f'controller.type: must be one of {sorted(LAWS)}, '
                              f'got {self.kind!r}')
        unknown = sorted(set(self.law_gains) - set(LAWS))
        if unknown:
            raise ConfigError(f'controller: {unknown[0]!r} is no law of {sorted(LAWS)}')
        gains = {**default_gains(), **self.law_gains}
        for name, value in gains.items():
            if type(value) is not LAWS[name].gains:
                raise ConfigError(f'controller.{name}: expected {LAWS[name].gains.__name__}, '
                                  f'got {type(value).__name__}')
        object.__setattr__(self, 'law_gains', gains)
        object.__setattr__(self, 'torque_limit', vector(
            'torque_limit', self.torque_limit, size=gain_joints(self.gains)))
        check_fields(self)
        # joints None are the URDF's own: the controller counts them when it loads it.
        joints = None if self.urdf_arm is None else self.urdf_arm.joints
        if joints is not None and len(joints) != len(self.torque_limit):
            raise ConfigError(f'torque_limit: expected {len(joints)} values '
                              f'(one per joint), got {len(self.torque_limit)}')

    @property
    def gains(self):
        """Return the gains of the law that runs, ``law_gains[kind]``."""
        return self.law_gains[self.kind]

    def with_gains(self, name: str, **changes) -> 'ControllerConfig':
        """Return this config with the gains of law ``name`` changed by ``changes``."""
        return replace(self, law_gains={**self.law_gains,
                                        name: replace(self.law_gains[name], **changes)})


@dataclass(frozen=True)
class ControlOutput:
    """
    One control step: torque and the internal signals plotted by the paper, each (n,).

    ``tau`` is already saturated; ``saturated`` flags the joints where the law asked for
    more than the limit.
    """

    tau: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    s: np.ndarray
    phi_hat: np.ndarray
    saturated: np.ndarray


def _joint_floats(name: str, x, n: int) -> list:
    """Return input ``name`` as n Python floats; InputError unless shape (n,) and finite."""
    if type(x) is np.ndarray and x.shape == (n,) and x.dtype.char == 'd':
        values = x.tolist()
        if all(map(math.isfinite, values)):
            return values
    x = np.asarray(x)
    if x.shape != (n,):
        raise InputError(f'{name}: expected {n} values, got shape {x.shape}')
    if not np.all(np.isfinite(x)):
        raise InputError(f'{name}: non-finite value {x.tolist()}')
    return x.astype(float).tolist()


def _check_joints(section: str, gains, n: int) -> None:
    """Raise ConfigError naming the per-joint gains if their length is not the arm's n."""
    given = gain_joints(gains)
    if given != n:
        name = next(f.name for f in fields(gains) if isinstance(getattr(gains, f.name), tuple))
        raise ConfigError(f'{section}.{name}: expected {n} values (one per joint of the '
                          f'model), got {given}')


class Controller(SampledLaw):
    """
    A law of ``LAWS`` as a sampled-data controller for one arm of n joints, on floats.

    Holds what the caller owns: the law's state ``state`` and its last ``rate``, the
    time of the last update (``SampledLaw``), the gains, the controller's model and the
    torque limit. The model is the paper's arm (``ArmParameters``, its closed form
    ``TwoLinkModel``) or any model with ``n``, ``inertia``, ``coriolis_torque`` and
    ``gravity`` (a ``core.urdf_model.UrdfModel``); gains and torque limit have one value
    per joint.
    """

    def __init__(self, gains, model=ArmParameters(), gravity_compensation: bool = True,
                 torque_limit=URDF_EFFORT_LIMITS, law: Optional[Law] = None):
        law = law_of(gains) if law is None else law
        self.name = law.name
        self.model = TwoLinkModel(model) if isinstance(model, ArmParameters) else model
        self.n = self.model.n
        _check_joints(self.name, gains, self.n)
        self.gains = gains
        self.gravity_compensation = gravity_compensation
        self.torque_limit = np.asarray(vector(
            'torque_limit', torque_limit, size=self.n,
            check=bounds_of(ControllerConfig, 'torque_limit').check_finite))
        super().__init__(law, self.n)

    def check_gains(self, gains) -> None:
        """Raise ConfigError unless ``gains`` are of this law and of this arm's n joints."""
        if not isinstance(gains, type(self.gains)):
            raise ConfigError(f'{self.name}: expected {type(self.gains).__name__}')
        _check_joints(self.name, gains, self.n)

    def set_gains(self, gains) -> None:
        """Swap in new, already validated gains; state is kept (bumpless for phi_hat)."""
        self.check_gains(gains)
        self.gains = gains

    def update(self, t: float, q, v, ref: ReferenceSample) -> ControlOutput:
        """
        Control torque at time ``t`` [s] from state (q, v) and reference ``ref``.

        Raises InputError on malformed or non-finite inputs or time going backwards;
        the controller's state is then unchanged.
        """
        n = self.n
        out = self._step(t, _joint_floats('q', q, n), _joint_floats('dq', v, n),
                         _joint_floats('q_d', ref.q, n), _joint_floats('dq_d', ref.v, n),
                         _joint_floats('ddq_d', ref.a, n))
        return ControlOutput(np.array(out.tau), np.array(out.e1), np.array(out.e2),
                             np.array(out.s), np.array(out.phi_hat), np.array(out.saturated))

    def step(self, t: float, q, v, ref) -> ControlStep:
        """
        ``update`` on Python floats the caller has checked finite (a node's hot path).

        ``q``, ``v``: n floats each; ``ref``: 3n floats (q_d, dq_d, ddq_d). Returns the
        step's lists of n floats (``ControlStep``). Raises InputError if time goes
        backwards (the state is then unchanged).
        """
        n = self.n
        return self._step(t, q, v, ref[:n], ref[n:2 * n], ref[2 * n:])

    def _step(self, t, q, v, q_d, v_d, a_d) -> ControlStep:
        terms, lims, k = self._terms(q, v)
        return self.advance(t, q, v, q_d, v_d, a_d, terms, k, lims)

    def _terms(self, q, v) -> tuple:
        """Return ((B rows, C dq, g) at (q, v), torque limits, the law's constants)."""
        model, lims, k = self._constants()
        if type(model) is InertiaGroups:  # the paper's arm: closed form
            s1, _, s2, c2, s12, _ = FloatOps.trig(q[0], q[1])
            return rigid_body_rows(model, s1, s2, c2, s12, *v), lims, k
        q, v = np.array(q), np.array(v)
        g = model.gravity(q).tolist() if self.gravity_compensation else [0.0] * self.n
        return (model.inertia(q).tolist(), model.coriolis_torque(q, v).tolist(), g), lims, k

    def _constants(self) -> tuple:
        """
        Return (model, (lim_1, ..., lim_n), the law's constants), cached.

        For the paper's arm the model is its ``inertia_groups``, gravity zero without
        compensation. The cache holds the objects it was built from, so replacing the
        model, gains or torque limit (``set_gains`` swaps the immutable gains) or
        switching gravity compensation refreshes it.
        """
        key, consts = self.__dict__.get('_fast_cache', ((None,) * 4, None))
        if (key[0] is not self.model or key[1] is not self.gains
                or key[2] is not self.torque_limit or key[3] is not self.gravity_compensation):
            model = self.model
            if isinstance(model, TwoLinkModel):
                p = model.params
                model = InertiaGroups(*map(float, inertia_groups(
                    p.m1, p.m2, p.l1, p.p1, p.p2, p.I1, p.I2,
                    p.g if self.gravity_compensation else 0.0)))
            lims = tuple(np.asarray(self.torque_limit, float).tolist())
            consts = (model, lims, self.law.constants(self.gains))
            self._fast_cache = ((self.model, self.gains, self.torque_limit,
                                 self.gravity_compensation), consts)
        return consts


def make_controller(config, model=None) -> Controller:
    """
    Build the controller ``config.kind`` with its gains and model.

    The model is ``model`` if given (any model of n joints, e.g. a
    ``core.urdf_model.UrdfModel``), else the URDF arm of ``config.urdf_arm``, else the
    paper arm of ``config.model``.
    """
    if model is None:
        model = config.model if config.urdf_arm is None else config.urdf_arm.load()
    return Controller(config.gains, model, config.gravity_compensation, config.torque_limit,
                      law=LAWS[config.kind])
