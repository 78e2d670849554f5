"""
The simulated arm, eq. (27)/(36).

    B ddq + C dq + F_v dq + F_s sgn(dq) + g = tau - J^T h_e - tau_d

``tau_d`` is the external disturbance torque in the sense of eq. (1) (a load on the
joint) and ``h_e`` the force the tip exerts on its environment (x, y) in N. Their sum
with friction is the lumped disturbance phi that ABSMC estimates, eq. (43).
"""

from dataclasses import dataclass
import importlib.util
from typing import Any, NamedTuple, Optional

import numpy as np

from twolink_ros.core.errors import ConfigError
from twolink_ros.core.integrate import rk4
from twolink_ros.core.model import (ArmParameters, array_trig, ArrayOps, FloatOps, Friction,
                                    friction_torque, InertiaGroups, rigid_body_terms,
                                    solve_2x2, tip_force_torque, TwoLinkModel, UrdfArm)
from twolink_ros.core.real_arm import Actuator, ArmPhysics, Sensor, staged
from twolink_ros.core.validate import bounded, bounds_of, check_fields, integer, vector

# Plant engines (docs/ENGINES.md): the RK4 of this module, or MuJoCo (core/engine.py).
ENGINES = ('rk4', 'mujoco')
ENGINE_NAMES = {'rk4': 'RK4', 'mujoco': 'MuJoCo RK4'}  # what integrates, in a report


@dataclass(frozen=True)
class PlantConfig:
    """
    Everything the plant simulator needs besides its inputs.

    The arm is the paper's (``arm``, two joints) unless ``urdf_arm`` names an arm of a
    URDF; then friction and the initial state have one value per joint of it, and the tip
    force is (x, y, z) in its base frame, or (x, y) for (x, y, 0). ``engine`` integrates
    it: ``rk4`` (this module) or ``mujoco`` (``engine.MujocoPlant``). What a real arm adds
    (``real_arm``): ``physics`` (armature, Stribeck friction, a payload: MuJoCo only),
    ``sensor`` and ``actuator``; all off by default.
    """

    arm: ArmParameters = ArmParameters()
    friction: Friction = Friction()
    tip_force: tuple = (0.0, 0.0)
    initial_position: tuple = (0.0, 0.0)
    initial_velocity: tuple = (0.0, 0.0)
    rate: float = bounded(1000.0, minimum=1.0, maximum=20000.0)
    substeps: int = bounded(10, minimum=1, maximum=1000)
    urdf_arm: Optional[UrdfArm] = None
    engine: str = bounded('rk4', choices=ENGINES)
    physics: ArmPhysics = ArmPhysics()
    sensor: Sensor = Sensor()
    actuator: Actuator = Actuator()

    def __post_init__(self):
        check_fields(self)
        n = 2 if self.urdf_arm is None else len(self.urdf_arm.joints)
        vector('friction.viscous', self.friction.viscous, size=n)
        tip = self.tip_force
        # An arm of a URDF takes (x, y, z) or the planar (x, y), the paper arm (x, y).
        axes = 3 if self.urdf_arm is not None and np.size(tip) == 3 else 2
        if self.urdf_arm is not None and np.size(tip) not in (2, 3):
            raise ConfigError(f'tip_force: expected (x, y, z) or (x, y) [N] in the base '
                              f'frame, got {tip!r}')
        object.__setattr__(self, 'tip_force', vector('tip_force', tip, size=axes))
        object.__setattr__(self, 'initial_position',
                           vector('initial_position', self.initial_position, size=n))
        object.__setattr__(self, 'initial_velocity',
                           vector('initial_velocity', self.initial_velocity, size=n))
        if self.engine == 'mujoco':
            _check_mujoco(self.urdf_arm, self.arm)
        physics = self.physics.sized(n, self.friction.coulomb)
        object.__setattr__(self, 'physics', physics)
        if not physics.nominal and self.engine != 'mujoco':
            added = ('armature' if any(physics.armature) else 'friction.static'
                     if any(physics.static_friction) else 'payload.mass')
            raise ConfigError(f'{added}: needs engine: mujoco (the RK4 plant is the '
                              "controller's own model, without armature, Stribeck friction "
                              'or payload)')

    @property
    def staged(self) -> bool:
        """Tell whether a sensor or an actuator stage stands between plant and controller."""
        return self.sensor.active or self.actuator.active

    @property
    def period_ns(self) -> int:
        """Control period in integer nanoseconds, the unit of every stamp."""
        return int(round(1e9 / self.rate))


def _check_mujoco(urdf_arm, arm: ArmParameters) -> None:
    """Refuse what the MuJoCo engine cannot simulate, before any process starts."""
    if importlib.util.find_spec('mujoco') is None:
        raise ConfigError("engine: mujoco needs the Python package 'mujoco' (pip install "
                          'mujoco; requirements.txt has it)')
    if urdf_arm is not None:
        return
    # MuJoCo loads the paper arm from urdf/twolink.urdf, which is Table 1 (test_engine).
    table_1 = ArmParameters()
    for name in ('m1', 'm2', 'l1', 'l2', 'p1', 'p2', 'I1', 'I2'):
        if getattr(arm, name) != getattr(table_1, name):
            raise ConfigError(
                f'engine: mujoco simulates the paper arm of urdf/twolink.urdf (Table 1, '
                f'{name} = {getattr(table_1, name):g}); arm.{name} = {getattr(arm, name):g} '
                'differs: give a URDF of that arm in arm.urdf')


class PlantSimulator:
    """State x = (q, dq) of the arm, advanced by RK4 under a held torque and disturbance."""

    def __init__(self, config: PlantConfig):
        self.config = config
        self.model = TwoLinkModel(config.arm)
        self.friction = config.friction
        self.x = np.concatenate([config.initial_position, config.initial_velocity])

    @property
    def q(self) -> np.ndarray:
        """Joint positions [rad], (2,)."""
        return self.x[:2].copy()

    @property
    def v(self) -> np.ndarray:
        """Joint velocities [rad/s], (2,)."""
        return self.x[2:].copy()

    def lumped_disturbance(self, q, v, tau_d, tip_force, tau=None) -> np.ndarray:
        """
        Return the true phi = F_v dq + F_s sgn(dq) + J^T h_e + tau_d, eq. (27), (36), (43).

        ``lumped_disturbance`` of the arm's state on floats, (2,); ``tau`` (the torque
        applied) is not needed: this plant is the nominal model.
        """
        (q1, q2), (v1, v2), (td1, td2), (he1, he2) = (
            np.asarray(a, float).tolist() for a in (q, v, tau_d, tip_force))
        hc1, hc2 = self.config.tip_force
        return np.array(lumped_disturbance(self.dynamics_params(), FloatOps.trig(q1, q2), v1,
                                           v2, td1, td2, (hc1 + he1, hc2 + he2)))

    def _lumped_disturbance_series(self, q, v, tau_d, tip_force, tau=None) -> np.ndarray:
        """``lumped_disturbance`` row by row over a run: every argument (N, 2) -> (N, 2)."""
        q, v, tau_d = (np.asarray(a, float).T for a in (q, v, tau_d))
        h_e = (np.asarray(self.config.tip_force) + np.asarray(tip_force, float)).T
        params = self.dynamics_params()._replace(ops=ArrayOps)
        return np.stack(lumped_disturbance(params, array_trig(*q), *v, *tau_d, tuple(h_e)),
                        axis=1)

    def state_lists(self) -> tuple:
        """Return (q, dq) as lists of floats (what a message carries)."""
        x = self.x.tolist()
        return x[:2], x[2:]

    def step(self, t: float, dt: float, tau, tau_d=(0.0, 0.0), tip_force=(0.0, 0.0)):
        """
        Advance the state by ``dt`` seconds holding all inputs (zero-order hold).

        This is ``rk4(arm_dynamics, ...)`` on Python floats (a non-finite state gives NaN:
        ``FloatOps.trig``).
        """
        self.x = np.array(rk4(arm_dynamics, t, self.x.tolist(),
                              self.arm_inputs(tau, tau_d, tip_force), dt,
                              self.config.substeps, self.dynamics_params()), dtype=float)

    def arm_inputs(self, tau, tau_d=(0.0, 0.0), tip_force=(0.0, 0.0)) -> tuple:
        """
        Return the ``u`` of ``arm_dynamics`` as floats: tau, tau_d and the total tip force.

        The total is the plant's constant contact force plus ``tip_force``, added once
        per held period rather than in every evaluation of the dynamics (None: no force).
        """
        (tau1, tau2), (td1, td2), (he1, he2) = (np.asarray(a, float).tolist()
                                                for a in (tau, tau_d, tip_force))
        hc1, hc2 = self.config.tip_force
        return tau1, tau2, td1, td2, tip_force_of(hc1 + he1, hc2 + he2)

    def dynamics_params(self) -> 'ArmConstants':
        """Return the ``params`` of ``arm_dynamics`` for this plant on floats, cached."""
        key, consts = self.__dict__.get('_fast_cache', ((None, None), None))
        if key[0] is not self.model or key[1] is not self.friction:
            consts = self._fast_constants()
        return consts

    def _fast_constants(self) -> 'ArmConstants':
        """
        Return model and friction constants as Python floats, cached.

        The cache holds the ``model`` and ``friction`` objects it was built from, so
        replacing either (they are immutable) refreshes it.
        """
        m, fr = self.model, self.friction
        p = m.params
        consts = ArmConstants(InertiaGroups(*map(float, m._groups)), float(p.l1), float(p.l2),
                              *map(float, fr.viscous), *map(float, fr.coulomb), FloatOps)
        self._fast_cache = ((m, fr), consts)
        return consts


class ArmConstants(NamedTuple):
    """
    The ``params`` of ``arm_dynamics``: the paper arm's constants and friction.

    Each a float (one arm) or a lane array (B,) (a batch, friction per lane); ``ops``
    the elementwise primitives of that kind (``model.FloatOps`` or ``ArrayOps``). They
    ride with the constants because the constants' kind fixes them, and ``rk4`` hands
    ``f`` one ``params``; a batch loop's ``LaneOps`` also carries the trig cache that its
    controller and its plant share.
    """

    groups: InertiaGroups  # of B(q) and g(q), ``model.inertia_groups``
    l1: Any                # link lengths [m]
    l2: Any
    viscous1: Any          # F_v per joint [N m s/rad]
    viscous2: Any
    coulomb1: Any          # F_s per joint [N m]
    coulomb2: Any
    ops: type


def tip_force_of(he1, he2):
    """Return the tip force (he1, he2) [N] as ``arm_dynamics`` takes it: None if zero."""
    return (he1, he2) if he1 or he2 else None


def lumped_disturbance(params: ArmConstants, trig, v1, v2, td1, td2, h_e) -> tuple:
    """
    Return phi = F_v dq + F_s sgn(dq) + J^T h_e + tau_d per joint, eq. (27), (36), (43).

    The one form of the paper arm's lumped disturbance (the plant's dynamics and its
    recorded phi): ``trig`` the sines and cosines of q (``FloatOps.trig``), ``h_e`` the
    total tip force (he1, he2) [N] or None (no contact, the common case: a sweep's
    every step). Floats or lane arrays, as ``params``.
    """
    _, l1, l2, fv1, fv2, fs1, fs2, ops = params
    phi1 = friction_torque(fv1, fs1, v1, ops.sign)
    phi2 = friction_torque(fv2, fs2, v2, ops.sign)
    if h_e is not None:
        tip1, tip2 = tip_force_torque(l1, l2, trig, h_e)
        phi1 = phi1 + tip1
        phi2 = phi2 + tip2
    return phi1 + td1, phi2 + td2


def arm_dynamics(t, x, u, params: ArmConstants) -> tuple:
    """
    dx/dt of eq. (27)/(36): the one implementation, for one arm and for a batch.

    ``x = (q1, q2, dq1, dq2)``, ``u = (tau1, tau2, tau_d1, tau_d2, h_e)`` with h_e the
    total force at the tip or None (``tip_force_of``); ``params`` an ``ArmConstants``.
    Each entry is a float or a lane array (the tip force is shared by all lanes).
    ddq = B^-1 (tau - phi - C dq - g) with the ``lumped_disturbance`` phi, by the
    closed-form 2x2 solve.
    """
    q1, q2, v1, v2 = x
    tau1, tau2, td1, td2, h_e = u
    trig = params.ops.trig(q1, q2)
    phi1, phi2 = lumped_disturbance(params, trig, v1, v2, td1, td2, h_e)
    s1, _, s2, c2, s12, _ = trig
    b11, b12, b22, cv1, cv2, g1, g2 = rigid_body_terms(params.groups, s1, s2, c2, s12, v1, v2)
    a1, a2 = solve_2x2(b11, b12, b22, ((tau1 - phi1) - cv1) - g1, ((tau2 - phi2) - cv2) - g2)
    return v1, v2, a1, a2


def joint_lumped_disturbance(viscous, coulomb, v, tau_d, tip_torque=None) -> np.ndarray:
    """
    Return phi = F_v dq + F_s sgn(dq) + J^T h_e + tau_d of an arm of n joints, eq. (43).

    Arrays (n,) for one arm or (n, B) for lanes (friction per lane); ``tip_torque`` is
    J^T h_e, or None without a tip force.
    """
    phi = friction_torque(viscous, coulomb, v)
    if tip_torque is not None:
        phi = phi + tip_torque
    return phi + tau_d


def make_plant(config: PlantConfig):
    """
    Return the simulator of ``config``'s arm and engine, behind its sensor and actuator.

    RK4: ``UrdfPlant`` of its URDF, else the paper's ``PlantSimulator``; MuJoCo:
    ``engine.MujocoPlant`` of either; a ``real_arm.StagedPlant`` around it when a sensor
    or actuator stage is on.
    """
    if config.engine == 'mujoco':
        from twolink_ros.core.engine import MujocoPlant  # MuJoCo: only its runs import it
        plant = MujocoPlant(config)
    elif config.urdf_arm is None:
        plant = PlantSimulator(config)
    else:
        plant = UrdfPlant(config.urdf_arm.load(), config.friction, config.tip_force,
                          config.initial_position, config.initial_velocity, config.substeps)
    return staged(plant, config.sensor, config.actuator)


def _tip_3d(force) -> np.ndarray:
    """Return a tip force as (x, y, z); a planar (x, y) is (x, y, 0)."""
    force = np.asarray(force, float)
    return np.append(force, 0.0) if force.shape == (2,) else force


class UrdfPlant:
    """
    An arm of n joints from its URDF, simulated: eq. (27)/(36) in matrix form.

        B(q) ddq + C(q, dq) dq + F_v dq + F_s sgn(dq) + g(q) = tau - J(q)^T h_e - tau_d

    The rigid body is the ``UrdfModel``'s (ABA), the friction one ``Friction`` per joint
    (default: the URDF's ``<dynamics damping friction>``), h_e a force (3,) at the tip
    frame in the base frame. The state is (q, dq), two arrays, advanced by the one RK4
    under held inputs, as ``PlantSimulator`` advances the paper arm's.
    """

    def __init__(self, model, friction: Friction = None, tip_force=(0.0, 0.0, 0.0),
                 initial_position=None, initial_velocity=None, substeps: int = 10):
        n = model.n
        self.model = model
        self.friction = friction if friction is not None else Friction(
            tuple(model.friction.viscous), tuple(model.friction.coulomb))
        vector('friction.viscous', self.friction.viscous, size=n)
        self.tip_force = _tip_3d(vector('tip_force', tip_force,
                                        size=2 if len(tip_force) == 2 else 3))
        self.q = np.array(vector('initial_position', np.zeros(n) if initial_position is None
                                 else initial_position, size=n))
        self.v = np.array(vector('initial_velocity', np.zeros(n) if initial_velocity is None
                                 else initial_velocity, size=n))
        self.substeps = bounds_of(PlantConfig, 'substeps').check(
            'substeps', integer('substeps', substeps))

    def lumped_disturbance(self, q, v, tau_d, tip_force, tau=None) -> np.ndarray:
        """
        Return phi = F_v dq + F_s sgn(dq) + J^T h_e + tau_d, (n,), h_e with the contact.

        ``tau`` (the torque applied) is not needed: this plant is the nominal model.
        """
        return self._phi(q, v, tau_d, self.tip_force + _tip_3d(tip_force))

    def _phi(self, q, v, tau_d, h_e) -> np.ndarray:
        fr = self.friction
        return joint_lumped_disturbance(np.asarray(fr.viscous), np.asarray(fr.coulomb), v,
                                        tau_d, self.model.jacobian(q).T @ h_e)

    def _lumped_disturbance_series(self, q, v, tau_d, tip_force, tau=None) -> np.ndarray:
        """``lumped_disturbance`` row by row over a run: (N, n); tip forces (N, 2 or 3)."""
        return np.array([self.lumped_disturbance(*row) for row in zip(q, v, tau_d, tip_force)]
                        ).reshape(-1, self.q.size)

    def state_lists(self) -> tuple:
        """Return (q, dq) as lists of floats (what a message carries)."""
        return self.q.tolist(), self.v.tolist()

    def dynamics(self, t: float, x, u, params=None) -> tuple:
        """(dq, ddq) for x = (q, dq) and u = (tau, tau_d, h_e total), arrays."""
        q, v = x
        tau, tau_d, tip_force = u
        return v, self.model.forward_dynamics(q, v, tau - self._phi(q, v, tau_d, tip_force))

    def step(self, t: float, dt: float, tau, tau_d=None, tip_force=None) -> None:
        """Advance (q, dq) by ``dt`` seconds holding every input (zero-order hold)."""
        n = self.model.n
        u = (np.asarray(tau, float), np.zeros(n) if tau_d is None else np.asarray(tau_d, float),
             self.tip_force + (0.0 if tip_force is None else _tip_3d(tip_force)))
        self.q, self.v = rk4(self.dynamics, t, (self.q, self.v), u, dt, self.substeps)
