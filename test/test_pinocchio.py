"""
TwoLinkModel against Pinocchio's rigid-body algorithms on the shipped URDF.

Two independent computations of the same quantities: the paper's closed-form scalar
equations (twolink_ros.core.model) and Pinocchio's recursive algorithms (CRBA, RNEA,
ABA, frame kinematics) on urdf/twolink.urdf. Gravity is set along the base +x axis,
the frame in which q = 0 hangs down.
"""

from pathlib import Path

import numpy as np
import pytest

from twolink_ros.core.model import ArmParameters, TwoLinkModel

pin = pytest.importorskip('pinocchio')

URDF = Path(__file__).resolve().parents[1] / 'urdf' / 'twolink.urdf'
N_STATES = 300
TOL = 1e-9


@pytest.fixture(scope='module')
def pin_model():
    """Pinocchio model and data of the URDF, gravity g along +x."""
    model = pin.buildModelFromUrdf(str(URDF))
    model.gravity.linear = np.array([ArmParameters().g, 0.0, 0.0])
    return model, model.createData()


@pytest.fixture(scope='module')
def arm():
    """Return the closed-form model with Table 1 parameters."""
    return TwoLinkModel(ArmParameters())


def states(seed, n=N_STATES):
    """Yield ``n`` seeded random (q, v, a) triples, angles over a full turn."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield (rng.uniform(-np.pi, np.pi, 2), rng.uniform(-5.0, 5.0, 2),
               rng.uniform(-20.0, 20.0, 2))


def crba(model, data, q):
    """Return Pinocchio's mass matrix, symmetrised (CRBA fills the upper half)."""
    upper = np.triu(pin.crba(model, data, q))
    return upper + np.triu(upper, 1).T


def test_urdf_structure(pin_model):
    """The URDF has the two revolute joints by name and a tip frame."""
    model, _ = pin_model
    assert (model.nq, model.nv) == (2, 2)
    assert list(model.names)[1:] == ['joint1', 'joint2']
    assert model.existFrame('tip')
    np.testing.assert_allclose(model.effortLimit, [10.0, 5.0])
    assert np.all(np.asarray(model.velocityLimit) > 0.0)


def test_urdf_inertial_values_match_table_1(pin_model):
    """Masses, centre-of-mass offsets and izz in the URDF are the paper's Table 1."""
    model, _ = pin_model
    p = ArmParameters()
    for joint, (m, c, izz) in zip((1, 2), ((p.m1, p.p1, p.I1), (p.m2, p.p2, p.I2))):
        inertia = model.inertias[joint]
        assert inertia.mass == pytest.approx(m, abs=1e-15)
        np.testing.assert_allclose(inertia.lever, [c, 0.0, 0.0], atol=1e-15)
        assert inertia.inertia[2, 2] == pytest.approx(izz, abs=1e-15)


def test_inertia_matches_crba(pin_model, arm):
    """B(q) of eq. (35) equals the CRBA mass matrix."""
    model, data = pin_model
    for q, _, _ in states(1):
        np.testing.assert_allclose(arm.inertia(q), crba(model, data, q), rtol=0, atol=TOL)


def test_coriolis_and_gravity_match_rnea(pin_model, arm):
    """C(q, v) v + g(q) equals RNEA with a = 0 and Pinocchio's nonLinearEffects."""
    model, data = pin_model
    for q, v, _ in states(2):
        ours = arm.coriolis_torque(q, v) + arm.gravity(q)
        np.testing.assert_allclose(ours, pin.rnea(model, data, q, v, np.zeros(2)),
                                   rtol=0, atol=TOL)
        np.testing.assert_allclose(ours, pin.nonLinearEffects(model, data, q, v),
                                   rtol=0, atol=TOL)


def test_gravity_matches_generalized_gravity(pin_model, arm):
    """g(q) = (D1, D2) equals Pinocchio's generalised gravity alone."""
    model, data = pin_model
    for q, _, _ in states(3):
        np.testing.assert_allclose(arm.gravity(q), pin.computeGeneralizedGravity(model, data, q),
                                   rtol=0, atol=TOL)


def test_coriolis_matrix(pin_model, arm):
    """C(q, v) v equals the scalar-form torque, and C equals Pinocchio's Coriolis matrix."""
    model, data = pin_model
    for q, v, _ in states(4):
        c = arm.coriolis(q, v)
        np.testing.assert_allclose(c @ v, arm.coriolis_torque(q, v), rtol=0, atol=TOL)
        np.testing.assert_allclose(c, pin.computeCoriolisMatrix(model, data, q, v),
                                   rtol=0, atol=TOL)


def test_inverse_dynamics_matches_rnea(pin_model, arm):
    """B a + C v + g equals RNEA at random accelerations."""
    model, data = pin_model
    for q, v, a in states(5):
        np.testing.assert_allclose(arm.inverse_dynamics(q, v, a), pin.rnea(model, data, q, v, a),
                                   rtol=0, atol=TOL)


def test_forward_dynamics_matches_aba(pin_model, arm):
    """B^-1 (tau - C v - g) equals ABA at random torques."""
    model, data = pin_model
    rng = np.random.default_rng(6)
    for q, v, _ in states(7):
        tau = rng.uniform(-5.0, 5.0, 2)
        np.testing.assert_allclose(arm.forward_dynamics(q, v, tau),
                                   pin.aba(model, data, q, v, tau), rtol=0, atol=TOL)


def test_energies_match(pin_model, arm):
    """Kinetic and potential energy equal Pinocchio's (base at the origin, U(0) offset 0)."""
    model, data = pin_model
    for q, v, _ in states(8):
        assert arm.kinetic_energy(q, v) == pytest.approx(
            pin.computeKineticEnergy(model, data, q, v), abs=TOL)
        assert arm.potential_energy(q) == pytest.approx(
            pin.computePotentialEnergy(model, data, q), abs=TOL)


def test_tip_kinematics_match_frame(pin_model, arm):
    """tip_position and J(q) of eq. (37) equal the x/y rows of the `tip` frame."""
    model, data = pin_model
    tip = model.getFrameId('tip')
    for q, _, _ in states(9):
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        np.testing.assert_allclose(arm.tip_position(q), data.oMf[tip].translation[:2],
                                   rtol=0, atol=TOL)
        assert data.oMf[tip].translation[2] == pytest.approx(0.0, abs=TOL)
        jac = pin.computeFrameJacobian(model, data, q, tip, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(arm.jacobian(q), jac[:2], rtol=0, atol=TOL)


def test_hanging_configuration(pin_model, arm):
    """At q = 0 the tip hangs along +x at l1 + l2 and gravity torque vanishes."""
    model, data = pin_model
    q = np.zeros(2)
    np.testing.assert_allclose(arm.tip_position(q), [1.2, 0.0], atol=1e-15)
    np.testing.assert_allclose(pin.computeGeneralizedGravity(model, data, q), 0.0, atol=1e-15)
