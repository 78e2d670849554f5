"""Properties of the arm model, the friction law, the plant and the RK4 integrator."""

from dataclasses import replace
import math

import numpy as np
import paper_arm_oracle as oracle
import pytest

from twolink_ros.core.errors import ConfigError
from twolink_ros.core.integrate import rk4, rk4_any, rk4_four
from twolink_ros.core.model import (ArmParameters, ArrayOps, FloatOps, Friction, inertia_groups,
                                    LaneOps, rigid_body_terms, TwoLinkModel)
from twolink_ros.core.plant import arm_dynamics, PlantConfig, PlantSimulator, tip_force_of

ARM = TwoLinkModel(ArmParameters())
EPS = np.finfo(float).eps


def random_states(seed, n=200):
    """Yield ``n`` seeded random (q, v) pairs, angles over a full turn."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(-np.pi, np.pi, 2), rng.uniform(-5.0, 5.0, 2)


def energy(model, x):
    """Total energy KE + U [J] of state x = (q, v)."""
    return model.kinetic_energy(x[:2], x[2:]) + model.potential_energy(x[:2])


def test_inertia_symmetric_positive_definite():
    """B(q) is exactly symmetric with a positive smallest eigenvalue at any q."""
    smallest = math.inf
    for q, _ in random_states(10):
        b = ARM.inertia(q)
        assert np.array_equal(b, b.T)
        smallest = min(smallest, np.linalg.eigvalsh(b).min())
    assert smallest > 1e-3


def test_inertia_at_stretched_and_folded_configurations():
    """B11 = I1 + I2 + m1 p1^2 + m2 p2^2 + m2 l1^2 + 2 m2 l1 p2 c2, by hand at c2 = +-1."""
    # a = 0.064 + 0.016 + 0.1*0.16 + 0.1*0.04 + 0.1*0.64 = 0.164, b = 0.1*0.8*0.2 = 0.016
    # d = 0.016 + 0.1*0.04 = 0.02
    np.testing.assert_allclose(ARM.inertia([0.3, 0.0]), [[0.196, 0.036], [0.036, 0.02]],
                               rtol=1e-12)
    np.testing.assert_allclose(ARM.inertia([0.3, np.pi]), [[0.132, 0.004], [0.004, 0.02]],
                               rtol=1e-12)


def test_db_minus_2c_skew_symmetric():
    """N = dB/dt - 2C(q, v) is skew-symmetric, eq. (40); dB/dt by central difference."""
    h = 1e-6
    for q, v in random_states(11):
        db = (ARM.inertia(q + h * v) - ARM.inertia(q - h * v)) / (2.0 * h)
        n = db - 2.0 * ARM.coriolis(q, v)
        np.testing.assert_allclose(n + n.T, 0.0, atol=1e-8)
        assert abs(v @ n @ v) < 1e-8


def test_coriolis_matrix_times_v_is_coriolis_torque():
    """C(q, v) v equals the scalar forms (30), (32)."""
    for q, v in random_states(12):
        np.testing.assert_allclose(ARM.coriolis(q, v) @ v, ARM.coriolis_torque(q, v),
                                   rtol=0, atol=1e-14)


def test_gravity_is_gradient_of_potential():
    """g(q) = dU/dq, central difference of the potential (29)."""
    h = 1e-6
    for q, _ in random_states(13):
        grad = [(ARM.potential_energy(q + h * e) - ARM.potential_energy(q - h * e)) / (2 * h)
                for e in np.eye(2)]
        np.testing.assert_allclose(ARM.gravity(q), grad, rtol=0, atol=1e-8)


def test_jacobian_is_derivative_of_tip_position():
    """J(q) of eq. (37) equals the central difference of tip_position."""
    h = 1e-6
    for q, _ in random_states(14):
        cols = [(ARM.tip_position(q + h * e) - ARM.tip_position(q - h * e)) / (2 * h)
                for e in np.eye(2)]
        np.testing.assert_allclose(ARM.jacobian(q), np.array(cols).T, rtol=0, atol=1e-8)


def test_tip_position_formula():
    """Tip = (l1 c1 + l2 c12, l1 s1 + l2 s12); q = 0 hangs along +x."""
    np.testing.assert_allclose(ARM.tip_position([0.0, 0.0]), [1.2, 0.0], atol=1e-15)
    np.testing.assert_allclose(ARM.tip_position([np.pi / 2, -np.pi / 2]), [0.4, 0.8],
                               atol=1e-15)


def test_inverse_and_forward_dynamics_agree():
    """forward_dynamics(q, v, inverse_dynamics(q, v, a)) = a and back again."""
    rng = np.random.default_rng(15)
    for q, v in random_states(16):
        a = rng.uniform(-20.0, 20.0, 2)
        tau = ARM.inverse_dynamics(q, v, a)
        np.testing.assert_allclose(ARM.forward_dynamics(q, v, tau), a, rtol=0, atol=1e-10)
        np.testing.assert_allclose(ARM.inverse_dynamics(q, v, ARM.forward_dynamics(q, v, tau)),
                                   tau, rtol=0, atol=1e-12)


def test_power_balance():
    """dE/dt = v . tau along the rigid-body dynamics (energy functions vs dynamics)."""
    rng = np.random.default_rng(17)
    h = 1e-6
    for q, v in random_states(18):
        tau = rng.uniform(-3.0, 3.0, 2)
        x = np.concatenate([q, v])
        dx = np.concatenate([v, ARM.forward_dynamics(q, v, tau)])
        de = (energy(ARM, x + h * dx) - energy(ARM, x - h * dx)) / (2.0 * h)
        assert de == pytest.approx(v @ tau, abs=1e-7)


def _energy_drift(dt, substeps, duration=2.0):
    """Largest |E(t) - E(0)| [J] of the unforced, frictionless plant, and the step count."""
    cfg = PlantConfig(initial_position=(1.0, -0.5), initial_velocity=(0.5, 2.0),
                      substeps=substeps)
    plant = PlantSimulator(cfg)
    e0 = energy(plant.model, plant.x)
    n = int(round(duration / dt))
    drift = 0.0
    for k in range(n):
        plant.step(k * dt, dt, (0.0, 0.0))
        drift = max(drift, abs(energy(plant.model, plant.x) - e0))
    return drift, n * substeps


def test_energy_conserved_without_torque_and_friction():
    """
    Energy drift of RK4 is truncation (h^4) plus round-off, nothing physical.

    The bound is computed, not tuned: the drift at a coarse step h_c = 5 ms, scaled by
    (h / h_c)^4 for RK4 with a factor 2 of margin, plus a round-off allowance of
    10 eps |E| per step. A model whose C, g or energy disagreed (a sign, a missing term)
    would gain or lose energy at a rate independent of h and fail the bound.
    """
    coarse, _ = _energy_drift(5e-3, 1)
    fine, steps = _energy_drift(1e-3, 1)
    scale = 1.5  # J, above |KE| + |U| of this motion (|U| <= 1.18 J, KE ~ 0.24 J)
    bound = 2.0 * coarse * (1e-3 / 5e-3) ** 4 + 10.0 * EPS * scale * steps
    assert coarse < 1e-8
    assert fine < bound
    # The plant as configured for the paper (1 kHz, 10 RK4 substeps): round-off only.
    drift, steps = _energy_drift(1e-3, 10)
    assert drift < 10.0 * EPS * scale * steps


def test_friction_dissipates_energy():
    """With viscous friction and no torque, energy falls (the same run conserves it above)."""
    cfg = PlantConfig(friction=Friction(viscous=(0.05, 0.05)),
                      initial_position=(1.0, -0.5), initial_velocity=(0.5, 2.0))
    plant = PlantSimulator(cfg)
    e0 = energy(plant.model, plant.x)
    for k in range(500):
        plant.step(k * 1e-3, 1e-3, (0.0, 0.0))
    assert energy(plant.model, plant.x) < e0 - 1e-3


def test_rk4_fourth_order_on_arm_dynamics():
    """Halving the step divides the RK4 error by about 16 (reference: DOP853 at 1e-13)."""
    solve_ivp = pytest.importorskip('scipy.integrate').solve_ivp
    plant = PlantSimulator(PlantConfig())
    x0 = np.array([1.0, -0.5, 0.5, 2.0])
    u = np.array([0.3, -0.1, 0.0, 0.0, 0.0, 0.0])

    def f(t, x, u=u):
        return oracle.dynamics(plant.config)(t, x, u)

    exact = solve_ivp(f, (0.0, 1.0), x0, method='DOP853', rtol=1e-13, atol=1e-14).y[:, -1]
    errors = [np.abs(np.array(rk4(arm_dynamics, 0.0, x0.tolist(), plant.arm_inputs(u[:2]), 1.0,
                                  n, plant.dynamics_params())) - exact).max()
              for n in (20, 40, 80)]
    ratios = [errors[i] / errors[i + 1] for i in range(2)]
    assert errors[-1] > 1e-11  # well above the reference's own error
    for ratio in ratios:
        assert 12.0 < ratio < 20.0


def test_rk4_exact_on_cubic():
    """RK4 integrates dx/dt = 3 t^2 + u exactly (polynomial of degree <= 4), each component."""
    def f(t, x, u, params):
        return tuple(p * (3.0 * t ** 2 + u) for p in params)

    x = rk4(f, 1.0, (2.0, 1.0, 0.0, -1.0), 0.5, 0.7, substeps=3, params=(1.0, 2.0, 0.5, -1.0))
    exact = (1.7 ** 3 - 1.0) + 0.5 * 0.7
    assert x == pytest.approx((2.0 + exact, 1.0 + 2.0 * exact, 0.5 * exact, -1.0 - exact),
                              abs=1e-13)


def test_rk4_on_joint_arrays_equals_it_on_floats():
    """The one RK4 on (q, dq) arrays of n joints equals it on the 2n floats, bit for bit."""
    stiffness, damping = np.array([4.0, 9.0, 1.5]), np.array([0.3, 0.1, 0.7])

    def on_arrays(t, x, u, params):
        q, v = x
        return v, u - stiffness * q - damping * v + np.sin(t)

    def on_floats(t, x, u, params):
        q, v = np.array(x[:3]), np.array(x[3:])
        dq, dv = on_arrays(t, (q, v), u, params)
        return (*dq.tolist(), *dv.tolist())

    u = np.array([0.2, -0.4, 0.1])
    q0, v0 = np.array([0.5, -1.0, 2.0]), np.array([0.0, 0.3, -0.2])
    q, v = rk4(on_arrays, 0.1, (q0, v0), u, 1e-2, 7)
    flat = rk4(on_floats, 0.1, (*q0.tolist(), *v0.tolist()), u, 1e-2, 7)
    assert (*q.tolist(), *v.tolist()) == flat


def test_rk4_unrolled_four_equals_the_general_scheme():
    """The paper arm's unrolled RK4 and the scheme for any size give the same bits."""
    plant = PlantSimulator(PlantConfig(friction=Friction((0.02, 0.03), (0.01, 0.02)),
                                       tip_force=(0.1, 0.2)))
    x0 = (1.0, -0.5, 0.5, 2.0)
    u = plant.arm_inputs(np.array([0.3, -0.1]))
    for substeps in (1, 3):
        unrolled = rk4_four(arm_dynamics, 0.2, x0, u, 1e-3, substeps, plant.dynamics_params())
        general = rk4_any(arm_dynamics, 0.2, x0, u, 1e-3, substeps, plant.dynamics_params())
        assert unrolled == general


def test_rk4_runs_lane_arrays_as_floats():
    """The one RK4 on lane arrays equals it lane by lane on floats (the batch and one arm)."""
    plant = PlantSimulator(PlantConfig(friction=Friction((0.02, 0.03), (0.01, 0.02)),
                                       tip_force=(0.1, 0.2)))
    rng = np.random.default_rng(3)
    x = rng.uniform(-2.0, 2.0, (4, 5))
    u = (0.3, -0.1, 0.2, 0.1, tip_force_of(0.05, -0.02))
    params = plant.dynamics_params()
    lanes = rk4(arm_dynamics, 0.0, tuple(x), u, 1e-3, 4, params._replace(ops=ArrayOps))
    for i in range(5):
        one = rk4(arm_dynamics, 0.0, tuple(x[:, i].tolist()), u, 1e-3, 4, params)
        np.testing.assert_allclose([c[i] for c in lanes], one, rtol=0, atol=1e-14)


def test_friction_torque():
    """F_v v + F_s sgn(v) per joint, zero Coulomb term at v = 0."""
    fr = Friction(viscous=(0.02, 0.5), coulomb=(0.01, 0.2))
    np.testing.assert_allclose(fr.torque(np.array([2.0, -3.0])),
                               [0.02 * 2.0 + 0.01, 0.5 * -3.0 - 0.2], rtol=1e-15)
    np.testing.assert_allclose(fr.torque(np.zeros(2)), [0.0, 0.0])
    np.testing.assert_allclose(Friction().torque(np.array([1.0, -1.0])), [0.0, 0.0])


@pytest.mark.parametrize('field', ['viscous', 'coulomb'])
@pytest.mark.parametrize('bad', [-0.1, float('nan'), float('inf')])
def test_friction_validation(field, bad):
    """Negative or non-finite friction coefficients are rejected, naming the field."""
    with pytest.raises(ConfigError, match=rf'friction\.{field}\[1\]'):
        Friction(**{field: (0.0, bad)})


def test_friction_coefficients_are_kept_as_tuples_of_floats():
    """Lists and arrays are normalised (the dataclass is frozen, its values immutable)."""
    fr = Friction(viscous=[1, 0.5], coulomb=np.array([0.25, 2.0]))
    assert (fr.viscous, fr.coulomb) == ((1.0, 0.5), (0.25, 2.0))
    assert all(type(x) is float for x in fr.viscous + fr.coulomb)


def test_friction_wrong_length():
    """Friction needs one coefficient of each kind per joint; the paper's plant has two."""
    with pytest.raises(ConfigError, match=r'friction\.coulomb: expected 3 values, got 2'):
        Friction(viscous=(0.1, 0.1, 0.1))
    assert Friction((0.1,) * 7, (0.2,) * 7).torque(np.ones(7)) == pytest.approx([0.3] * 7)
    with pytest.raises(ConfigError, match=r'friction\.viscous: expected 2 values, got 3'):
        PlantConfig(friction=Friction((0.1,) * 3, (0.1,) * 3))


ARM_FIELDS = ['m1', 'm2', 'l1', 'l2', 'p1', 'p2', 'I1', 'I2', 'g']


@pytest.mark.parametrize('field', ARM_FIELDS)
@pytest.mark.parametrize('bad', [-1.0, float('nan'), float('inf'), 'heavy'])
def test_arm_parameters_validation(field, bad):
    """Each bad arm parameter gives ConfigError naming that parameter."""
    with pytest.raises(ConfigError, match=rf'^{field}:'):
        ArmParameters(**{field: bad})


@pytest.mark.parametrize('field', ['m1', 'm2', 'l1', 'l2', 'I1', 'I2'])
def test_arm_parameters_zero_rejected(field):
    """Masses, lengths and inertias must be strictly positive."""
    with pytest.raises(ConfigError, match=rf'^{field}:'):
        ArmParameters(**{field: 0.0})


def test_arm_parameters_is_configerror_a_valueerror():
    """A ConfigError is a ValueError, so generic callers can catch it."""
    with pytest.raises(ValueError):
        ArmParameters(m1=-1.0)


def test_mass_scale():
    """with_mass_scale scales B(q) and g(q) linearly; a bad scale names mass_scale."""
    heavy = TwoLinkModel(ArmParameters().with_mass_scale(1.5))
    q = np.array([0.4, -1.1])
    np.testing.assert_allclose(heavy.inertia(q), 1.5 * ARM.inertia(q), rtol=1e-14)
    np.testing.assert_allclose(heavy.gravity(q), 1.5 * ARM.gravity(q), rtol=1e-14)
    with pytest.raises(ConfigError, match='^mass_scale: '):
        ArmParameters().with_mass_scale(0.0)


def test_plant_held_still_by_static_torque():
    """
    Holding torque tau = g(q) + J^T h_e + tau_d keeps the arm at rest, eq. (27), (36).

    Viscous friction only: Coulomb F_s sgn(v) switches on round-off velocities and makes
    the plant chatter at rest (about 1e-4 rad/s with F_s = 0.05 N m), as eq. (27) does.
    """
    q0 = (0.7, -0.4)
    cfg = PlantConfig(initial_position=q0, tip_force=(0.3, -0.2),
                      friction=Friction(viscous=(0.1, 0.1)))
    plant = PlantSimulator(cfg)
    tau_d, extra = np.array([0.2, -0.1]), np.array([0.05, 0.1])
    h_e = np.asarray(cfg.tip_force) + extra
    tau = ARM.gravity(np.array(q0)) + ARM.jacobian(np.array(q0)).T @ h_e + tau_d
    for k in range(200):
        plant.step(k * 1e-3, 1e-3, tau, tau_d, extra)
    np.testing.assert_allclose(plant.q, q0, atol=1e-12)
    np.testing.assert_allclose(plant.v, 0.0, atol=1e-12)
    # The true lumped disturbance at rest is J^T h_e + tau_d (friction is zero at v = 0).
    np.testing.assert_allclose(plant.lumped_disturbance(plant.q, plant.v, tau_d, extra),
                               tau - ARM.gravity(np.array(q0)), atol=1e-12)


def test_plant_config_validation():
    """Bad plant settings name their field."""
    with pytest.raises(ConfigError, match='substeps'):
        PlantConfig(substeps=0)
    with pytest.raises(ConfigError, match='rate'):
        PlantConfig(rate=-1.0)
    with pytest.raises(ConfigError, match='initial_position'):
        PlantConfig(initial_position=(0.0,))
    with pytest.raises(ConfigError, match='tip_force'):
        PlantConfig(tip_force=(0.0, float('nan')))


@pytest.mark.parametrize('changes, message', [
    ({'rate': 0.5}, 'rate: must be >= 1, <= 20000, got 0.5'),
    ({'rate': 30000.0}, 'rate: must be >= 1, <= 20000, got 30000.0'),
    ({'substeps': 2000}, 'substeps: must be >= 1, <= 1000, got 2000'),
])
def test_plant_config_has_the_bounds_of_its_parameters(changes, message):
    """The plant.rate and plant.substeps a node refuses: PlantConfig took them."""
    with pytest.raises(ConfigError) as err:
        PlantConfig(**changes)
    assert str(err.value) == message


def test_plant_step_is_rk4_of_its_dynamics():
    """
    PlantSimulator.step equals RK4 of the readable eq. (27)/(36) ODE to round-off.

    The oracle (test/paper_arm_oracle.py) is written from the equations on its own;
    the model tests above (and test_pinocchio.py) check the physics term by term.
    """
    rng = np.random.default_rng(19)
    cfg = PlantConfig(friction=Friction((0.02, 0.03), (0.01, 0.02)), tip_force=(0.1, 0.2),
                      substeps=4)
    for _ in range(100):
        plant = PlantSimulator(cfg)
        plant.x = np.concatenate([rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3.0, 3.0, 2)])
        u = rng.uniform(-2.0, 2.0, 6)
        expected = rk4(oracle.dynamics(cfg), 0.0, plant.x.copy(), u, 1e-3, cfg.substeps)
        plant.step(0.0, 1e-3, u[:2], u[2:4], u[4:])
        np.testing.assert_allclose(plant.x, expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize('ops', [FloatOps, ArrayOps])
def test_rigid_body_terms_equal_the_reference(ops):
    """The one B, C dq, g (floats and lane arrays), and the model's, equal the oracle's."""
    p = ArmParameters(m1=0.3, m2=0.2, l1=0.7, l2=0.5, p1=0.3, p2=0.25, I1=0.05, I2=0.02)
    model = TwoLinkModel(p)
    groups = inertia_groups(p.m1, p.m2, p.l1, p.p1, p.p2, p.I1, p.I2, p.g)
    for q, v in random_states(23, 50):
        s1, _, s2, c2, s12, _ = ops.trig(*q.tolist())
        b11, b12, b22, cv1, cv2, g1, g2 = rigid_body_terms(groups, s1, s2, c2, s12, *v.tolist())
        tol = 1e-13
        for got_b, got_cv, got_g in (([[b11, b12], [b12, b22]], [cv1, cv2], [g1, g2]),
                                     (model.inertia(q), model.coriolis_torque(q, v),
                                      model.gravity(q))):
            np.testing.assert_allclose(got_b, oracle.inertia(p, q), rtol=0, atol=tol)
            np.testing.assert_allclose(got_cv, oracle.coriolis_torque(p, q, v), rtol=0, atol=tol)
            np.testing.assert_allclose(got_g, oracle.gravity(p, q), rtol=0, atol=tol)
        np.testing.assert_allclose(model.jacobian(q), oracle.jacobian(p, q), rtol=0, atol=tol)


def test_arm_dynamics_equals_the_reference():
    """arm_dynamics on floats equals the readable dynamics of the oracle."""
    plant = PlantSimulator(PlantConfig(friction=Friction((0.02, 0.03), (0.01, 0.02)),
                                       tip_force=(0.1, 0.2)))
    f = oracle.dynamics(plant.config)
    rng = np.random.default_rng(5)
    for i in range(100):
        x = rng.uniform(-3.0, 3.0, 4)
        u = rng.uniform(-2.0, 2.0, 6)
        if i % 4 == 0:
            u[4:] = -np.asarray(plant.config.tip_force)  # no contact force at all
        got = arm_dynamics(0.0, x.tolist(), plant.arm_inputs(u[:2], u[2:4], u[4:]),
                           plant.dynamics_params())
        np.testing.assert_allclose(got, f(0.0, x, u), rtol=0, atol=1e-12)


def test_lane_ops_reuse_trig_only_for_the_same_arrays():
    """LaneOps.trig returns ArrayOps.trig; a second call on the same arrays reuses it."""
    ops = LaneOps()
    q1, q2 = np.array([0.1, -2.0, 3.0]), np.array([0.5, 0.2, -1.0])
    first = ops.trig(q1, q2)
    assert ops.trig(q1, q2) is first
    for got, want in zip(first, ArrayOps.trig(q1, q2)):
        np.testing.assert_array_equal(got, want)
    for other in ((q1.copy(), q2), (q1, q2 + 1.0), (q2, q1)):  # equal values or not: new
        ops.trig(q1, q2)
        got = ops.trig(*other)
        assert got is not first
        for a, b in zip(got, ArrayOps.trig(*other)):
            np.testing.assert_array_equal(a, b)


def test_non_finite_state_runs_the_same_dynamics_on_numpy():
    """An infinite angle gives a (4,) NaN state through arm_dynamics on ArrayOps, no error."""
    plant = PlantSimulator(PlantConfig(friction=Friction((0.02, 0.03), (0.01, 0.02)),
                                       tip_force=(0.1, 0.2)))
    plant.x = np.array([np.inf, 0.0, 0.0, 0.0])
    plant.step(0.0, 1e-3, [0.1, 0.0], [0.0, 0.2], [0.3, 0.0])
    assert plant.x.shape == (4,) and np.all(np.isnan(plant.x))
    # A finite state whose sum overflows takes the same path.
    plant.x = np.array([1e308, 1e308, 0.0, 0.0])
    plant.step(0.0, 1e-3, [0.0, 0.0])
    assert plant.x.shape == (4,) and np.isnan(plant.x).any()


def test_plant_follows_a_replaced_model_friction_or_config():
    """The float constants are cached per object; each replacement is used at once."""
    base = PlantConfig(friction=Friction((0.02, 0.03), (0.01, 0.02)), substeps=2)
    other = PlantConfig(arm=ArmParameters(m2=0.3, I2=0.03), substeps=2,
                        friction=Friction((0.5, 0.4), (0.2, 0.1)), tip_force=(0.3, -0.2))
    x0 = np.array([0.4, -0.3, 0.2, -0.1])
    for swap in ('model', 'friction', 'config'):
        plant = PlantSimulator(base)
        plant.x = x0.copy()
        plant.step(0.0, 1e-3, [0.1, 0.2])  # fills the cache
        value = {'model': TwoLinkModel(other.arm), 'friction': other.friction,
                 'config': replace(base, tip_force=other.tip_force)}[swap]
        setattr(plant, swap, value)
        plant.x = x0.copy()
        plant.step(0.0, 1e-3, [0.1, 0.2])
        swapped = {'model': replace(base, arm=other.arm),
                   'friction': replace(base, friction=other.friction),
                   'config': value}[swap]
        expected = rk4(oracle.dynamics(swapped), 0.0, x0, [0.1, 0.2] + [0.0] * 4, 1e-3, 2)
        np.testing.assert_allclose(plant.x, expected, rtol=0, atol=1e-13, err_msg=swap)


def test_phi_series_equals_lumped_disturbance_with_tip_forces():
    """The whole-run phi of simulate and lumped_disturbance equal the oracle's, tip forces in."""
    plant = PlantSimulator(PlantConfig(friction=Friction((0.02, 0.03), (0.01, 0.02)),
                                       tip_force=(0.1, -0.2)))
    rng = np.random.default_rng(11)
    q, v, tau_d, tip = (rng.uniform(-2.0, 2.0, (30, 2)) for _ in range(4))
    v[::5] = 0.0  # sgn(0) = 0 in the Coulomb term
    series = plant._lumped_disturbance_series(q, v, tau_d, tip)
    for k in range(30):
        want = oracle.lumped_disturbance(plant.config, q[k], v[k], tau_d[k], tip[k])
        np.testing.assert_allclose(series[k], want, rtol=0, atol=1e-14)
        np.testing.assert_allclose(plant.lumped_disturbance(q[k], v[k], tau_d[k], tip[k]), want,
                                   rtol=0, atol=1e-14)


def test_plant_config_defaults_are_the_schema_defaults_and_errors_name_the_field():
    """PlantConfig() is the plant node's default; a bad value is refused naming its field."""
    from twolink_ros.core import params
    spec = {s.name: s.default for s in params.PLANT}
    cfg = PlantConfig()
    assert (cfg.rate, cfg.substeps) == (spec['rate'], spec['substeps'])
    for name in ('initial_position', 'initial_velocity', 'tip_force'):
        assert getattr(cfg, name) == tuple(spec[name]), name
    for name, bad in (('rate', -1.0), ('substeps', 0), ('initial_position', (0.0,)),
                      ('initial_velocity', (0.0,)), ('tip_force', (0.0,))):
        with pytest.raises(ConfigError, match=f'^{name}: '):
            PlantConfig(**{name: bad})
    with pytest.raises(AttributeError):
        cfg.rate = 2.0  # frozen: the plant's constant cache relies on it
    normalised = PlantConfig(initial_position=[0.1, 0.2], initial_velocity=[0.3, 0.4],
                             tip_force=[0.5, 0.6])
    for name in ('initial_position', 'initial_velocity', 'tip_force'):
        assert type(getattr(normalised, name)) is tuple, name


def test_plant_config_period_in_ns_and_substeps_an_int():
    """period_ns is 1e9 / rate rounded (the unit of every stamp); substeps 3.0 becomes int 3."""
    assert PlantConfig().period_ns == 1_000_000
    assert PlantConfig(rate=400.0).period_ns == 2_500_000
    assert PlantConfig(rate=3000.0).period_ns == 333_333
    cfg = PlantConfig(substeps=3.0)
    assert type(cfg.substeps) is int and cfg.substeps == 3
    plant = PlantSimulator(cfg)
    plant.step(0.0, 1e-3, [0.1, 0.2])  # integrates (range(3.0) would raise)
    assert np.all(np.isfinite(plant.x))
