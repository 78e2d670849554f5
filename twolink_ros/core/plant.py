"""
The simulated arm, eq. (27)/(36).

    B ddq + C dq + F_v dq + F_s sgn(dq) + g = tau - J^T h_e - tau_d

``tau_d`` is the external disturbance torque in the sense of eq. (1) (a load on the
joint) and ``h_e`` the force the tip exerts on its environment (x, y) in N. Their sum
with friction is the lumped disturbance phi that ABSMC estimates, eq. (43).
"""

from dataclasses import dataclass
import math

import numpy as np

from twolink_ros.core.integrate import rk4
from twolink_ros.core.model import ArmParameters, Friction, TwoLinkModel
from twolink_ros.core.validate import integer, positive, vector


@dataclass(frozen=True)
class PlantConfig:
    """Everything the plant simulator needs besides its inputs."""

    arm: ArmParameters = ArmParameters()
    friction: Friction = Friction()
    tip_force: tuple = (0.0, 0.0)
    initial_position: tuple = (0.0, 0.0)
    initial_velocity: tuple = (0.0, 0.0)
    rate: float = 1000.0
    substeps: int = 10

    def __post_init__(self):
        object.__setattr__(self, 'tip_force', vector('tip_force', self.tip_force))
        object.__setattr__(self, 'initial_position',
                           vector('initial_position', self.initial_position))
        object.__setattr__(self, 'initial_velocity',
                           vector('initial_velocity', self.initial_velocity))
        positive('rate', self.rate)
        object.__setattr__(self, 'substeps', integer('substeps', self.substeps, minimum=1))

    @property
    def period_ns(self) -> int:
        """Control period in integer nanoseconds, the unit of every stamp."""
        return int(round(1e9 / self.rate))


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

    def lumped_disturbance(self, q, v, tau_d, tip_force) -> np.ndarray:
        """Return the true phi = F_v dq + F_s sgn(dq) + J^T h_e + tau_d, eq. (27), (36), (43)."""
        h_e = np.asarray(self.config.tip_force) + tip_force
        return self.friction.torque(v) + self.model.jacobian(q).T @ h_e + tau_d

    def _lumped_disturbance_series(self, q, v, tau_d, tip_force) -> np.ndarray:
        """``lumped_disturbance`` row by row over a run: every argument (N, 2) -> (N, 2)."""
        q, v = np.asarray(q, float), np.asarray(v, float)
        h_e = np.asarray(self.config.tip_force) + np.asarray(tip_force, float)
        jac = self.model.jacobian(q.T)  # (2, 2, N): J[i, j] per row
        jth = np.stack([jac[0, 0] * h_e[:, 0] + jac[1, 0] * h_e[:, 1],
                        jac[0, 1] * h_e[:, 0] + jac[1, 1] * h_e[:, 1]], axis=1)
        return self.friction.torque(v) + jth + tau_d

    def dynamics(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """dx/dt for x = (q, dq), u = (tau, tau_d, h_e extra) of shape (6,)."""
        q, v = x[:2], x[2:]
        phi = self.lumped_disturbance(q, v, u[2:4], u[4:6])
        a = self.model.forward_dynamics(q, v, u[:2] - phi)
        return np.concatenate([v, a])

    def step(self, t: float, dt: float, tau, tau_d=(0.0, 0.0), tip_force=(0.0, 0.0)):
        """
        Advance the state by ``dt`` seconds holding all inputs (zero-order hold).

        This is ``rk4(self.dynamics, t, x, u, dt, substeps)``; unless a subclass
        overrides ``dynamics`` it runs as the same arithmetic on Python floats
        (closed-form 2x2 solve), which agrees with the array form to round-off.
        """
        u = np.concatenate([tau, tau_d, tip_force]).astype(float)
        if u.shape == (6,) and type(self).dynamics is PlantSimulator.dynamics:
            try:
                self.x = np.array(self._rk4_floats(self.x.tolist(), u.tolist(), dt))
                return
            except (ValueError, ZeroDivisionError):
                pass  # non-finite state (math.sin(inf)): the array form gives NaN as before
        self.x = rk4(self.dynamics, t, self.x, u, dt, self.config.substeps)

    def _float_dynamics(self, u):
        """
        Return ``f(q1, q2, v1, v2) -> (ddq1, ddq2)`` on Python floats, ``u`` (6,) held.

        Inlines eq. (27)/(36) as ``dynamics`` does, term by term: friction, J^T(q) h_e,
        C(q, dq) dq, g(q), and B(q)^-1 solved in closed form.
        """
        key, consts = self.__dict__.get('_fast_cache', ((None, None, None), None))
        if key[0] is not self.model or key[1] is not self.friction or key[2] is not self.config:
            consts = self._fast_constants()
        a0, b0, d0, g1, g2, l1, l2, fv1, fv2, fs1, fs2, he1c, he2c = consts
        sin, cos = math.sin, math.cos
        tau1, tau2, td1, td2 = u[0], u[1], u[2], u[3]
        he1, he2 = he1c + u[4], he2c + u[5]

        def f(q1, q2, v1, v2):
            s1, c1 = sin(q1), cos(q1)
            s12, c12 = sin(q1 + q2), cos(q1 + q2)
            s2, c2 = sin(q2), cos(q2)
            # phi = F_v v + F_s sgn(v) + J^T h_e + tau_d
            sg1 = (v1 > 0.0) - (v1 < 0.0)
            sg2 = (v2 > 0.0) - (v2 < 0.0)
            j11 = -l1 * s1 - l2 * s12
            j12 = -l2 * s12
            j21 = l1 * c1 + l2 * c12
            j22 = l2 * c12
            phi1 = (fv1 * v1 + fs1 * sg1) + (j11 * he1 + j21 * he2) + td1
            phi2 = (fv2 * v2 + fs2 * sg2) + (j12 * he1 + j22 * he2) + td2
            # r = (tau - phi) - C v - g
            hs = b0 * s2
            r1 = ((tau1 - phi1) - (-hs * (2.0 * v1 * v2 + v2 * v2))) - (g1 * s1 + g2 * s12)
            r2 = ((tau2 - phi2) - hs * (v1 * v1)) - g2 * s12
            b12 = d0 + b0 * c2
            b11 = a0 + 2.0 * b0 * c2
            det = b11 * d0 - b12 * b12
            return (d0 * r1 - b12 * r2) / det, (b11 * r2 - b12 * r1) / det

        return f

    def _rk4_floats(self, x, u, dt):
        """Run RK4 of ``dynamics`` on Python floats: x (4 floats), u (6 floats) -> x (list)."""
        f = self._float_dynamics(u)
        n = self.config.substeps
        h = dt / n
        hh = 0.5 * h
        h6 = h / 6.0
        q1, q2, v1, v2 = x
        for _ in range(n):
            a1, a2 = f(q1, q2, v1, v2)
            k1q1, k1q2, k1v1, k1v2 = v1, v2, a1, a2
            y1, y2, w1, w2 = q1 + hh * k1q1, q2 + hh * k1q2, v1 + hh * k1v1, v2 + hh * k1v2
            a1, a2 = f(y1, y2, w1, w2)
            k2q1, k2q2, k2v1, k2v2 = w1, w2, a1, a2
            y1, y2, w1, w2 = q1 + hh * k2q1, q2 + hh * k2q2, v1 + hh * k2v1, v2 + hh * k2v2
            a1, a2 = f(y1, y2, w1, w2)
            k3q1, k3q2, k3v1, k3v2 = w1, w2, a1, a2
            y1, y2, w1, w2 = q1 + h * k3q1, q2 + h * k3q2, v1 + h * k3v1, v2 + h * k3v2
            a1, a2 = f(y1, y2, w1, w2)
            q1 = q1 + h6 * (k1q1 + 2.0 * k2q1 + 2.0 * k3q1 + w1)
            q2 = q2 + h6 * (k1q2 + 2.0 * k2q2 + 2.0 * k3q2 + w2)
            v1 = v1 + h6 * (k1v1 + 2.0 * k2v1 + 2.0 * k3v1 + a1)
            v2 = v2 + h6 * (k1v2 + 2.0 * k2v2 + 2.0 * k3v2 + a2)
        return [q1, q2, v1, v2]

    def _fast_constants(self) -> tuple:
        """
        Return model, friction and contact constants as Python floats, cached.

        The cache holds the ``model``, ``friction`` and ``config`` objects it was built
        from, so replacing any of them (they are immutable) refreshes it.
        """
        m, fr = self.model, self.friction
        p = m.params
        consts = (float(m._a), float(m._b), float(m._d), float(m._g1), float(m._g2),
                  float(p.l1), float(p.l2), *map(float, fr.viscous), *map(float, fr.coulomb),
                  *map(float, self.config.tip_force))
        self._fast_cache = ((m, fr, self.config), consts)
        return consts
