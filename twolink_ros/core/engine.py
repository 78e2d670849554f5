"""
An independent plant engine: MuJoCo (``plant.engine: mujoco``), loading the shipped URDFs.

The same arm and inputs as the RK4 plant (``plant.UrdfPlant``, ``plant.PlantSimulator``),

    B(q) ddq + C(q, dq) dq + F_v dq + F_s sgn(dq) + g(q) = tau - J(q)^T h_e - tau_d,

integrated by MuJoCo's own model and integrator (its URDF import, its recursive
dynamics, its fixed-step RK4 at ``period / substeps``). How each term enters
(docs/ENGINES.md):

- tau - tau_d: ``qfrc_applied``, held over the control period as in the RK4 plant;
- F_v dq: MuJoCo's joint ``damping`` (a passive force evaluated in every RK4 stage: the
  same physics as the RK4 plant's);
- J^T h_e: ``xfrc_applied`` = -h_e on a massless body at the tip frame's origin (MuJoCo maps it
  through the Jacobian in every stage: the same physics);
- F_s sgn(dq): ``qfrc_applied`` evaluated at the start of every MuJoCo step and held over
  it (1 / (rate substeps)); the RK4 plant evaluates it in every stage, so the two differ
  only in the steps where a velocity changes sign. MuJoCo's ``frictionloss`` is not
  used: it is a regularised constraint with stiction, not F_s sgn(dq).

What MuJoCo adds: the URDF's joint position limits, enforced as soft constraints (the
RK4 plant has none; the shipped scenarios stay inside them). Contacts are disabled (the
shipped URDFs have no collision geometry, and the RK4 plant has no contacts). Rotor
inertia is MuJoCo's ``armature``, a payload a body fixed to the tip, the Stribeck peak a
part of the dry friction (``real_arm.ArmPhysics``, all 0 by default).
"""

import re
import sys

import numpy as np

from twolink_ros.core.errors import ConfigError
from twolink_ros.core.plant import _tip_3d
from twolink_ros.core.real_arm import dry_friction, PAYLOAD_RADIUS

# MuJoCo's URDF import as this engine needs it: keep the URDF's inertias as given (no
# inertia from geometry, no rebalancing), keep the bodies of fixed joints (the tip frame),
# drop visual geometry.
COMPILER = ('<mujoco><compiler discardvisual="true" fusestatic="false" '
            'balanceinertia="false" inertiafromgeom="false" boundmass="0" '
            'boundinertia="0"/></mujoco>')
TIP_BODY = 'twolink_tip_point'  # massless body at the tip frame's origin: h_e acts on it
PAYLOAD_BODY = 'twolink_payload'  # the payload (real_arm.ArmPhysics), fixed to the tip

# The paper arm's URDF (Table 1), what MuJoCo loads for the arm of plant.arm.m1 .. g.
PAPER_URDF = 'package://twolink_ros/urdf/twolink.urdf'


def urdf_for_mujoco(text: str, keep_joints) -> str:
    """
    Return URDF ``text`` with the compiler options above and only ``keep_joints`` movable.

    Every other joint becomes fixed at 0, as ``UrdfModel`` locks it (Pinocchio's reduced
    model at the neutral configuration).
    """
    def lock(match):
        return match.group(0) if match.group(1) in keep_joints else re.sub(
            r'type\s*=\s*"[a-z]+"', 'type="fixed"', match.group(0))

    text = re.sub(r'<joint\b[^>]*\bname\s*=\s*"([^"]*)"[^>]*>', lock, text)
    robot = re.search(r'<robot\b[^>]*>', text)
    if robot is None:
        raise ConfigError('arm.urdf: no <robot> element')
    return text[:robot.end()] + COMPILER + text[robot.end():]


def load_mujoco(urdf_path, joints, tip_frame: str, gravity, payload):
    """
    Return ``(MjModel, joint qpos indices, tip body id)`` of an arm's URDF for this engine.

    ``joints`` the movable joints in chain order (others fixed at 0), ``tip_frame`` a link
    of the URDF (a MuJoCo body), ``gravity`` (3,) [m/s^2] in the base frame, ``payload``
    (mass [kg], centre of mass (3,) [m] in the tip frame). A massless body ``TIP_BODY`` is
    added at the tip frame's origin, and a payload of mass > 0 as a body fixed to the tip;
    contacts are disabled and the URDF's damping and friction cleared (the plant's own
    friction is set by the caller).
    """
    import mujoco  # 60 ms: only a MuJoCo plant pays it

    # MuJoCo's warnings as one line on stderr; its default also writes MUJOCO_LOG.TXT
    # into the working folder.
    mujoco.set_mju_user_warning(_warn)
    text = urdf_for_mujoco(open(urdf_path).read(), set(joints))
    try:
        spec = mujoco.MjSpec.from_string(text)
    except ValueError as err:
        raise ConfigError(f'arm.urdf: MuJoCo cannot load {str(urdf_path)!r}: '
                          f'{" ".join(str(err).split())}') from None
    tip = spec.body(tip_frame)
    if tip is None:
        raise ConfigError(f'arm.tip_frame: {tip_frame!r} is not a link of {str(urdf_path)!r} '
                          '(the MuJoCo engine applies the tip force at a link)')
    tip.add_body(name=TIP_BODY)
    mass, com = payload
    if mass > 0.0:
        tip.add_body(name=PAYLOAD_BODY, mass=mass, ipos=list(com),
                     inertia=[0.4 * mass * PAYLOAD_RADIUS ** 2] * 3, explicitinertial=True)
    model = spec.compile()
    model.opt.gravity[:] = gravity
    # No contacts (the RK4 plant has none); a diverging state goes on to NaN as the RK4
    # plant's does, instead of MuJoCo's silent reset to the initial state.
    model.opt.disableflags |= (mujoco.mjtDisableBit.mjDSBL_CONTACT
                               | mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.dof_damping[:] = 0.0
    model.dof_frictionloss[:] = 0.0
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    if names != list(joints):
        raise ConfigError(f'joints: MuJoCo has the movable joints {names} of '
                          f'{str(urdf_path)!r}, the plant {list(joints)}')
    return model, np.asarray(model.jnt_qposadr), model.body(TIP_BODY).id


def _warn(text: str) -> None:
    print(f'mujoco: {" ".join(text.split())}', file=sys.stderr, flush=True)


class MujocoPlant:
    """
    The arm simulated by MuJoCo, with the interface of ``UrdfPlant``.

    State (q, dq) in MuJoCo's ``MjData``; ``model`` is the plant's nominal kinematics
    (``TwoLinkModel`` or ``UrdfModel``: tip positions of the recorded series only).
    ``step`` advances ``substeps`` MuJoCo RK4 steps per held period.
    """

    def __init__(self, config):
        import mujoco

        from twolink_ros.core.model import TwoLinkModel
        from twolink_ros.core.urdf_model import resolve_urdf

        self._mj = mujoco
        arm, physics = config.urdf_arm, config.physics
        payload = (physics.payload_mass, physics.payload_com)
        if arm is None:
            params = config.arm
            model, self._qadr, self._tip = load_mujoco(
                resolve_urdf(PAPER_URDF), ('joint1', 'joint2'), 'tip', (params.g, 0.0, 0.0),
                payload)
            self.model = TwoLinkModel(params)
        else:
            self.model = arm.load()
            model, self._qadr, self._tip = load_mujoco(
                self.model.urdf, self.model.joint_names, self.model.tip_frame, arm.gravity,
                payload)
        self.mjmodel = model
        self.data = mujoco.MjData(model)
        self._scratch = mujoco.MjData(model)
        self.friction = config.friction
        model.dof_damping[:] = config.friction.viscous
        model.dof_armature[:] = physics.armature
        self._nominal = physics.nominal  # no model error: phi needs no acceleration
        self._dry = (np.asarray(config.friction.coulomb, float),
                     np.asarray(physics.static_friction, float), physics.stribeck_velocity)
        self.tip_force = _tip_3d(config.tip_force)
        self.substeps = config.substeps
        self.data.qpos[self._qadr] = config.initial_position
        self.data.qvel[:] = config.initial_velocity
        self._jacp = np.zeros((3, model.nv))
        self._bad = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                     mujoco.mjtWarning.mjWARN_BADQACC)

    @property
    def q(self) -> np.ndarray:
        """Joint positions [rad], (n,)."""
        return self.data.qpos[self._qadr].copy()

    @property
    def v(self) -> np.ndarray:
        """Joint velocities [rad/s], (n,)."""
        return self.data.qvel.copy()

    def state_lists(self) -> tuple:
        """Return (q, dq) as lists of floats (what a message carries)."""
        return self.data.qpos[self._qadr].tolist(), self.data.qvel.tolist()

    def _tip_jacobian(self, q) -> np.ndarray:
        """Return MuJoCo's translational Jacobian of the tip point at ``q``, (3, n)."""
        mj, d = self._mj, self._scratch
        d.qpos[self._qadr] = q
        mj.mj_kinematics(self.mjmodel, d)
        mj.mj_comPos(self.mjmodel, d)
        mj.mj_jacBody(self.mjmodel, d, self._jacp, None, self._tip)
        return self._jacp.copy()

    def lumped_disturbance(self, q, v, tau_d, tip_force, tau=None) -> np.ndarray:
        """
        Return the lumped disturbance phi the controller's model lacks, (n,).

        phi = F_v dq + F_s(dq) + J^T h_e + tau_d (h_e with the contact), and, for an arm
        with armature or a payload, their share: the model error

            (B(q) ddq + n(q, dq))_arm - (B0(q) ddq + n0(q, dq))_nominal,

        B, n (= C dq + g) MuJoCo's with armature and payload, B0, n0 the nominal arm's
        (``self.model``, what the controller is given), ddq the arm's acceleration at
        (q, dq) under ``tau`` [N m], the torque applied (needed for that share only).
        Then B0 ddq + C0 dq + g0 + phi = tau holds: eq. (43) with the model error in phi.
        """
        h_e = self.tip_force + _tip_3d(tip_force)
        v = np.asarray(v, float)
        dry = dry_friction(v, *self._dry)
        phi = (np.asarray(self.friction.viscous) * v + dry
               + self._tip_jacobian(q).T @ h_e + np.asarray(tau_d, float))
        if tau is None or self._nominal:
            return phi
        return phi + self._model_error(q, v, np.asarray(tau, float) - tau_d - dry, h_e)

    def _model_error(self, q, v, joint_force, h_e) -> np.ndarray:
        """(B ddq + n)_arm - (B0 ddq + n0)_nominal at (q, v) under ``joint_force``, (n,)."""
        mj, m, d = self._mj, self.mjmodel, self._scratch
        d.qpos[self._qadr], d.qvel[:] = q, v
        d.qfrc_applied[:] = joint_force
        d.xfrc_applied[self._tip, :3] = -h_e
        mj.mj_forward(m, d)  # damping is MuJoCo's passive force, as in step
        ddq = d.qacc.copy()
        arm = np.zeros(m.nv)
        mj.mj_mulM(m, d, arm, ddq)  # B ddq with the armature
        d.xfrc_applied[:] = 0.0
        return arm + d.qfrc_bias - self.model.inverse_dynamics(np.asarray(q, float), v, ddq)

    def _lumped_disturbance_series(self, q, v, tau_d, tip_force, tau=None) -> np.ndarray:
        """``lumped_disturbance`` row by row over a run: (N, n); tip forces (N, 2 or 3)."""
        if tau is None:
            rows = zip(q, v, tau_d, tip_force)
        else:
            rows = zip(q, v, tau_d, tip_force, tau)
        return np.array([self.lumped_disturbance(*row) for row in rows]
                        ).reshape(-1, len(self._qadr))

    def step(self, t: float, dt: float, tau, tau_d=None, tip_force=None) -> None:
        """
        Advance (q, dq) by ``dt`` seconds holding every input (zero-order hold).

        A state MuJoCo finds diverging (above 1e10 or non-finite: its BADQPOS, BADQVEL,
        BADQACC warnings) becomes NaN and stays so, as the RK4 plant's does.
        """
        mj, m, d = self._mj, self.mjmodel, self.data
        if self._diverged():
            d.qpos[:], d.qvel[:] = np.nan, np.nan
            return
        m.opt.timestep = dt / self.substeps
        # h_e is the force the tip exerts: the environment pushes back with -h_e.
        d.xfrc_applied[self._tip, :3] = -(self.tip_force + (
            0.0 if tip_force is None else _tip_3d(tip_force)))
        held = np.asarray(tau, float) - (0.0 if tau_d is None else np.asarray(tau_d, float))
        if not (self._dry[0].any() or self._dry[1].any()):
            d.qfrc_applied[:] = held
            mj.mj_step(m, d, nstep=self.substeps)
        else:
            for _ in range(self.substeps):  # dry friction of each step's start, held over it
                d.qfrc_applied[:] = held - dry_friction(d.qvel, *self._dry)
                mj.mj_step(m, d)
        d.time = t + dt
        if self._diverged():
            d.qpos[:], d.qvel[:] = np.nan, np.nan

    def _diverged(self) -> bool:
        warnings = self.data.warning
        return any(warnings[int(w)].number for w in self._bad)
