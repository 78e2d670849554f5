"""The simulated arm, eq. (27)/(36): B ddq + C dq + F_v dq + F_s sgn(dq) + g = tau - J^T h_e - tau_d.

``tau_d`` is the external disturbance torque in the sense of eq. (1) (a load on the
joint) and ``h_e`` the force the tip exerts on its environment (x, y) in N. Their sum
with friction is the lumped disturbance phi that ABSMC estimates, eq. (43).
"""

from dataclasses import dataclass

import numpy as np

from twolink_ros.core.errors import ConfigError
from twolink_ros.core.integrate import rk4
from twolink_ros.core.model import ArmParameters, Friction, TwoLinkModel
from twolink_ros.core.validate import positive, vector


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
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ConfigError(f'substeps: must be an integer >= 1, got {self.substeps}')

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
        """True phi = F_v dq + F_s sgn(dq) + J^T(q) h_e + tau_d, eq. (27), (36), (43)."""
        h_e = np.asarray(self.config.tip_force) + tip_force
        return self.friction.torque(v) + self.model.jacobian(q).T @ h_e + tau_d

    def dynamics(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """dx/dt for x = (q, dq), u = (tau, tau_d, h_e extra) of shape (6,)."""
        q, v = x[:2], x[2:]
        phi = self.lumped_disturbance(q, v, u[2:4], u[4:6])
        a = self.model.forward_dynamics(q, v, u[:2] - phi)
        return np.concatenate([v, a])

    def step(self, t: float, dt: float, tau, tau_d=(0.0, 0.0), tip_force=(0.0, 0.0)):
        """Advance the state by ``dt`` seconds holding all inputs (zero-order hold)."""
        u = np.concatenate([tau, tau_d, tip_force]).astype(float)
        self.x = rk4(self.dynamics, t, self.x, u, dt, self.config.substeps)
