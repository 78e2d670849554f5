"""
Lagrange model of the paper's planar two-link arm, eq. (27)-(37).

Frame: the base x axis points along gravity and joint angles are measured
from it, so q = 0 hangs straight down. With that frame the printed potential (29),
gravity terms D1, D2 of (31)/(33) and the Jacobian (37) agree. Two printing errors are
resolved rather than copied: D21 = D12 (symmetry of B), and the velocity terms follow
the scalar forms (30)/(32), not the matrix form (34).

Names follow Pinocchio: ``q, v (= dq), a (= ddq), tau``. Every array is shape (2,)
or (2, 2), SI units (rad, rad/s, N m, N).
"""

from dataclasses import dataclass, replace
import functools
import math
from typing import Any, NamedTuple, Optional

import numpy as np

from twolink_ros.core.validate import bounded, bounds_of, check_fields, vector

# Gravity in a URDF's base frame (z up, ROS REP 103) [m/s^2]; the paper arm's frame has it
# along base +x (``ArmParameters.g``).
URDF_GRAVITY = (0.0, 0.0, -9.81)


@dataclass(frozen=True)
class UrdfArm:
    """
    Which arm of a URDF to model: the file, its joints (chain order), tip frame, gravity.

    A plain description (a config holds it; no Pinocchio until ``load``). ``urdf`` is a
    path or a ``package://`` URL (``urdf_model.resolve_urdf``); ``tip_frame`` '' is the
    last link (of those the last of ``joints`` moves); ``joints`` None are the URDF's from
    the root to the tip frame.
    """

    urdf: str
    joints: Optional[tuple]
    tip_frame: str = ''
    gravity: tuple = URDF_GRAVITY
    # Every link's mass and inertia times this (a model error).
    mass_scale: float = bounded(1.0, minimum=0.0, exclusive=True)

    def __post_init__(self):
        if self.joints is not None:
            object.__setattr__(self, 'joints', tuple(str(j) for j in self.joints))
        object.__setattr__(self, 'gravity', vector('model.gravity', self.gravity, size=3))
        check_fields(self, 'model.')

    def load(self):
        """Return the ``UrdfModel`` (loaded once per description and process)."""
        return _load_urdf_arm(self)


@functools.lru_cache(maxsize=16)
def _load_urdf_arm(arm: UrdfArm):
    from twolink_ros.core.urdf_model import resolve_urdf, UrdfModel  # Pinocchio: 80 ms
    return UrdfModel(resolve_urdf(arm.urdf), joints=arm.joints, tip_frame=arm.tip_frame or None,
                     gravity=arm.gravity, mass_scale=arm.mass_scale)


@dataclass(frozen=True)
class ArmParameters:
    """
    Inertial and geometric parameters of the arm; defaults are the paper's Table 1.

    Masses in kg, lengths in m, centroidal inertias in kg m^2, gravity in m/s^2.
    ``p1``/``p2`` are the distances from each joint to its link's centre of mass.
    """

    m1: float = bounded(0.1, minimum=0.0, exclusive=True)
    m2: float = bounded(0.1, minimum=0.0, exclusive=True)
    l1: float = bounded(0.8, minimum=0.0, exclusive=True)
    l2: float = bounded(0.4, minimum=0.0, exclusive=True)
    p1: float = bounded(0.4, minimum=0.0)
    p2: float = bounded(0.2, minimum=0.0)
    I1: float = bounded(0.064, minimum=0.0, exclusive=True)
    I2: float = bounded(0.016, minimum=0.0, exclusive=True)
    g: float = bounded(9.81, minimum=0.0)

    def __post_init__(self):
        check_fields(self)

    def with_mass_scale(self, scale: float) -> 'ArmParameters':
        """Return a copy with both link masses and inertias multiplied by ``scale``."""
        scale = bounds_of(UrdfArm, 'mass_scale').check_finite('mass_scale', scale)
        return replace(self, m1=self.m1 * scale, m2=self.m2 * scale,
                       I1=self.I1 * scale, I2=self.I2 * scale)


@dataclass(frozen=True)
class Friction:
    """
    Joint friction of eq. (27): viscous F_v dq [N m s/rad] + Coulomb F_s sgn(dq) [N m].

    Per joint: two values for the paper arm (the default), n for an arm from its URDF.
    """

    viscous: tuple = bounded((0.0, 0.0), minimum=0.0)
    coulomb: tuple = bounded((0.0, 0.0), minimum=0.0)

    def __post_init__(self):
        object.__setattr__(self, 'viscous', vector('friction.viscous', self.viscous, size=None))
        object.__setattr__(self, 'coulomb', vector('friction.coulomb', self.coulomb,
                                                   size=len(self.viscous)))
        check_fields(self, 'friction.')

    def torque(self, v: np.ndarray) -> np.ndarray:
        """Friction torque F_v v + F_s sgn(v), shape (n,)."""
        return friction_torque(np.asarray(self.viscous), np.asarray(self.coulomb), v)


def friction_torque(viscous, coulomb, v, sign=np.sign):
    """
    Return F_v v + F_s sgn(v) [N m], the one form of the joint friction of eq. (27).

    Arrays of n joints, (n,) for one arm or (n, B) for lanes with their own; or one
    joint's floats with ``sign=FloatOps.sign`` (the paper arm's float path).
    """
    return viscous * v + coulomb * sign(v)


class TwoLinkModel:
    """
    Rigid-body terms of the arm: B(q), C(q, v), g(q), J(q) and tip kinematics.

    Constant groups of Table 1 parameters are computed once; each method is a pure
    function of its arguments.
    """

    n = 2  # joints, as ``UrdfModel.n``

    def __init__(self, params: ArmParameters = ArmParameters()):
        self.params = params
        p = params
        self._groups = inertia_groups(p.m1, p.m2, p.l1, p.p1, p.p2, p.I1, p.I2, p.g)

    def _terms(self, q, v=(0.0, 0.0)) -> tuple:
        """Return ``rigid_body_terms`` at (q, v) on numpy (each q, v a (2,) or (2, N))."""
        s1, _, s2, c2, s12, _ = array_trig(q[0], q[1])
        return rigid_body_terms(self._groups, s1, s2, c2, s12, v[0], v[1])

    def inertia(self, q: np.ndarray) -> np.ndarray:
        """Inertia matrix B(q) with centroidal inertias, eq. (35); symmetric, (2, 2)."""
        b11, b12, b22, *_ = self._terms(q)
        return np.array([[b11, b12], [b12, b22]])

    def coriolis(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Christoffel-form C(q, v), so that dB/dt - 2C is skew-symmetric, eq. (40)."""
        hs = self._groups.b * np.sin(q[1])
        return np.array([[-hs * v[1], -hs * (v[0] + v[1])], [hs * v[0], 0.0]])

    def coriolis_torque(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """C(q, v) v from the scalar forms: D112 v1 v2 + D122 v2^2 and D211 v1^2."""
        return np.array(self._terms(q, v)[3:5])

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque g(q) = (D1, D2) of (31), (33)."""
        return np.array(self._terms(q)[5:])

    def potential_energy(self, q: np.ndarray) -> float:
        """U = -m1 g p1 c1 - m2 g (l1 c1 + p2 c12) in J (x axis along gravity)."""
        c1, c12 = np.cos(q[0]), np.cos(q[0] + q[1])
        return float(-self._groups.g1 * c1 - self._groups.g2 * c12)

    def kinetic_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """Kinetic energy 1/2 v^T B(q) v in J, eq. (18)."""
        return float(0.5 * v @ self.inertia(q) @ v)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Tip velocity Jacobian J(q) of eq. (37), (2, 2), tip (x, y) per joint rate."""
        trig, l1, l2 = array_trig(q[0], q[1]), self.params.l1, self.params.l2
        return np.array([tip_force_torque(l1, l2, trig, (1.0, 0.0)),
                         tip_force_torque(l1, l2, trig, (0.0, 1.0))])

    def tip_position(self, q: np.ndarray) -> np.ndarray:
        """Tip position (x along gravity, y) in m."""
        p = self.params
        return np.array([p.l1 * np.cos(q[0]) + p.l2 * np.cos(q[0] + q[1]),
                         p.l1 * np.sin(q[0]) + p.l2 * np.sin(q[0] + q[1])])

    def tip_positions(self, q) -> np.ndarray:
        """Tip positions (N, 2) of joint positions ``q`` (N, 2), one row per instant."""
        return self.tip_position(np.asarray(q).T).T.reshape(-1, 2)

    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        """Rigid-body torque B a + C v + g, no friction or contact."""
        return self.inertia(q) @ a + self.coriolis_torque(q, v) + self.gravity(q)

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        """Rigid-body acceleration B^-1 (tau - C v - g), eq. (38) without friction."""
        b11, b12, b22, cv1, cv2, g1, g2 = self._terms(q, v)
        return np.array(solve_2x2(b11, b12, b22, (tau[0] - cv1) - g1, (tau[1] - cv2) - g2))


class InertiaGroups(NamedTuple):
    """
    The constant groups of B(q) and g(q), eq. (31), (33), (35) (``inertia_groups``).

    B11 = a + 2 b c2, B12 = B21 = d + b c2, B22 = d; g = (g1 s1 + g2 s12, g2 s12).
    Each a float (one arm) or a lane array (B,) (a batch).
    """

    a: Any   # [kg m^2]
    b: Any   # [kg m^2]
    d: Any   # [kg m^2]
    g1: Any  # [N m]
    g2: Any  # [N m]


def inertia_groups(m1, m2, l1, p1, p2, I1, I2, g) -> InertiaGroups:
    """
    Return the constant groups (a, b, d, g1, g2) of B(q) and g(q) (``InertiaGroups``).

    Floats for one arm or lane arrays (B,) for a batch: the same arithmetic.
    """
    return InertiaGroups(I1 + I2 + m1 * p1 ** 2 + m2 * p2 ** 2 + m2 * l1 ** 2, m2 * l1 * p2,
                         I2 + m2 * p2 ** 2, (m1 * p1 + m2 * l1) * g, m2 * p2 * g)


def rigid_body_terms(groups, s1, s2, c2, s12, v1, v2) -> tuple:
    """
    Return (b11, b12, b22, cv1, cv2, g1, g2): B(q), C(q, v) v and g(q) per component.

    The one form of the paper arm's rigid body (``TwoLinkModel``, the plant's
    ``arm_dynamics`` and the laws' model terms run it), from the ``inertia_groups`` and
    the sines and cosines of q (s12 = sin(q1 + q2)). Every argument is a float (one arm)
    or a lane array (a batch).
    """
    a, b, d, g1, g2 = groups
    hs = b * s2
    gs = g2 * s12
    return (a + 2.0 * b * c2, d + b * c2, d, -hs * (2.0 * v1 * v2 + v2 * v2), hs * (v1 * v1),
            g1 * s1 + gs, gs)


def rigid_body_rows(groups, s1, s2, c2, s12, v1, v2) -> tuple:
    """Return ``rigid_body_terms`` as (B rows, C dq, g): the form the laws take."""
    b11, b12, b22, cv1, cv2, g1, g2 = rigid_body_terms(groups, s1, s2, c2, s12, v1, v2)
    return ((b11, b12), (b12, b22)), (cv1, cv2), (g1, g2)


def tip_force_torque(l1, l2, trig, h_e) -> tuple:
    """
    Return J(q)^T h_e per joint [N m] for the tip force h_e = (he1, he2) [N], eq. (36).

    J(q) of eq. (37) is [[-l1 s1 - l2 s12, -l2 s12], [l1 c1 + l2 c12, l2 c12]], tip
    (x, y) per joint rate; ``trig`` the sines and cosines of q (``FloatOps.trig``). The
    rows of J are J^T of the unit forces (``TwoLinkModel.jacobian``).
    """
    s1, c1, _, _, s12, c12 = trig
    he1, he2 = h_e
    return ((-l1 * s1 - l2 * s12) * he1 + (l1 * c1 + l2 * c12) * he2,
            (-l2 * s12) * he1 + (l2 * c12) * he2)


def solve_2x2(b11, b12, b22, r1, r2) -> tuple:
    """Return B^-1 r for the symmetric B = [[b11, b12], [b12, b22]] by the closed form."""
    det = b11 * b22 - b12 * b12
    return (b22 * r1 - b12 * r2) / det, (b11 * r2 - b12 * r1) / det


def array_trig(q1, q2) -> tuple:
    """Return (s1, c1, s2, c2, s12, c12) of numpy angles, each by its own sine or cosine."""
    return (np.sin(q1), np.cos(q1), np.sin(q2), np.cos(q2), np.sin(q1 + q2),
            np.cos(q1 + q2))


class FloatOps:
    """
    Elementwise primitives on Python floats, for one arm (cheaper than numpy on 2-vectors).

    ``trig(q1, q2)`` is (s1, c1, s2, c2, s12, c12). The pure functions of the model, plant
    and laws take an ``ops`` so that one text runs on floats and on lane arrays.
    """

    @staticmethod
    def trig(q1, q2):
        """Return sin/cos of q1, q2 and q1 + q2."""
        sin, cos = math.sin, math.cos
        try:
            return sin(q1), cos(q1), sin(q2), cos(q2), sin(q1 + q2), cos(q1 + q2)
        except ValueError:  # an infinite angle (q1 + q2 may overflow): NaN, as numpy gives
            with np.errstate(invalid='ignore'):
                return tuple(float(f(x)) for x in (q1, q2, q1 + q2) for f in (np.sin, np.cos))

    @staticmethod
    def sign(x):
        """Return sgn(x) (0 at 0)."""
        return (x > 0.0) - (x < 0.0)

    @staticmethod
    def clip(x, lo, hi):
        """Clip x to [lo, hi]; x first keeps NaN, as np.clip does."""
        return min(max(x, lo), hi)

    any_of = staticmethod(any)

    @staticmethod
    def unless(cond, values) -> tuple:
        """Return ``values`` as a tuple, zeros where ``cond``."""
        return (0.0,) * len(values) if cond else tuple(values)


class ArrayOps:
    """The primitives of ``FloatOps`` on numpy arrays of lanes (also numpy scalars)."""

    @staticmethod
    def trig(q1, q2):
        """Return sin/cos of q1, q2 and q1 + q2 (the sum by the addition theorem)."""
        s1, c1, s2, c2 = np.sin(q1), np.cos(q1), np.sin(q2), np.cos(q2)
        return s1, c1, s2, c2, s1 * c2 + c1 * s2, c1 * c2 - s1 * s2

    sign = staticmethod(np.sign)
    clip = staticmethod(np.clip)

    @staticmethod
    def any_of(flags):
        """Elementwise or over a sequence of lane arrays."""
        return np.logical_or.reduce(flags)

    @staticmethod
    def unless(cond, values) -> tuple:
        """Return ``values`` as a tuple, zeros in the lanes where ``cond``."""
        return tuple([np.where(cond, 0.0, v) for v in values])


class LaneOps(ArrayOps):
    """
    ``ArrayOps`` whose ``trig`` keeps its last result, for one batch loop.

    Each step the controller and the plant's first RK4 stage take the sines of the same
    state arrays; on lane arrays they are the dearest part of a stage, so the second
    call reuses the first's (matched by identity: the loop never changes an array in
    place, and holding the arrays keeps their ids from being reused).
    """

    def __init__(self):
        self._last = (None, None, None)

    def trig(self, q1, q2):
        """Return the sines and cosines of ArrayOps, reused for the last two arrays."""
        last1, last2, out = self._last
        if q1 is not last1 or q2 is not last2:
            out = ArrayOps.trig(q1, q2)
            self._last = (q1, q2, out)
        return out
