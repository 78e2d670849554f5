"""ABSMC and the baseline laws: gain validation, the closed-form laws, adaptation, safety."""

from dataclasses import fields, FrozenInstanceError, replace
import os
from pathlib import Path
import pickle
import re
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from twolink_ros.core.controllers import (AbsmcGains, ComputedTorqueGains, Controller,
                                          ControllerConfig, LAWS, make_controller,
                                          PdGravityGains, SmcGains, StsmcGains,
                                          URDF_EFFORT_LIMITS)
from twolink_ros.core.disturbances import DisturbanceConfig, DisturbanceSet, Step
from twolink_ros.core.errors import ConfigError, InputError
from twolink_ros.core.model import ArmParameters, Friction, TwoLinkModel
from twolink_ros.core.plant import PlantConfig, PlantSimulator
from twolink_ros.core.references import ReferenceSample, SineReference
from twolink_ros.core.simulation import simulate
from twolink_ros.formats.params_file import load_scenario

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / 'config' / 'paper.yaml'
MODEL = TwoLinkModel(ArmParameters())
NAN, INF = float('nan'), float('inf')
# The laws are checked unsaturated (random states ask for large torques); saturation
# has its own tests below.
NO_LIMIT = (1e9, 1e9)
KINDS = list(LAWS)  # every law of the registry: a new one is tested by itself


def unlimited(kind, **kwargs):
    """Return the controller ``kind`` with default gains and no torque saturation."""
    return make_controller(ControllerConfig(kind=kind, torque_limit=NO_LIMIT, **kwargs))


def random_cases(seed, n=100):
    """Yield seeded random (q, v, reference sample) triples."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        ref = ReferenceSample(*(rng.uniform(-1.0, 1.0, 2) for _ in range(3)))
        yield rng.uniform(-np.pi, np.pi, 2), rng.uniform(-2.0, 2.0, 2), ref


@pytest.fixture(scope='module')
def paper():
    """Return the paper scenario, cut to 4 s (the pulse at 6 s is outside)."""
    return replace(load_scenario(PAPER), duration=4.0)


# --- gain validation -------------------------------------------------------------------

# Every diagonal gain of every law (a default of one value per joint of the paper arm).
VECTOR_GAINS = [(law.gains, name, f.name) for name, law in LAWS.items()
                for f in fields(law.gains) if isinstance(f.default, tuple) and len(f.default) == 2]


@pytest.mark.parametrize('cls, section, name', VECTOR_GAINS)
@pytest.mark.parametrize('bad', [0.0, -1.0, NAN, INF])
def test_vector_gain_bad_value_named(cls, section, name, bad):
    """A zero, negative or non-finite diagonal gain is rejected naming gain and index."""
    with pytest.raises(ConfigError, match=rf'^{section}\.{name}\[1\]:'):
        cls(**{name: (10.0, bad)})


@pytest.mark.parametrize('cls, section, name', VECTOR_GAINS)
@pytest.mark.parametrize('bad', [(1.0,), (1.0, 2.0, 3.0), 'fast'])
def test_vector_gain_wrong_length_named(cls, section, name, bad):
    """A diagonal gain needs exactly one value per joint."""
    with pytest.raises(ConfigError, match=rf'^{section}\.{name}'):
        cls(**{name: bad})


@pytest.mark.parametrize('name, bad', [
    *[(name, bad) for name in ('k2', 'phi_hat_limit') for bad in (0.0, -2.0, NAN, INF, 'big')],
    ('phi_hat_limit', (1.0, 2.0)), ('k2', (1.0, 2.0, 3.0)), ('k2', (1.0, 0.0)), ('k2', [NAN]),
    ('k2', ())])
def test_absmc_scalar_gain_bad_value_named(name, bad):
    """The projection bound is a finite scalar > 0; k2 one such value or one per joint."""
    with pytest.raises(ConfigError, match=rf'^absmc\.{name}'):
        AbsmcGains(**{name: bad})


@pytest.mark.parametrize('k2, want', [(4.0, (4.0, 4.0)), ([4.0], (4.0, 4.0)),
                                      ((4.0, 40.0), (4.0, 40.0)), (7, (7.0, 7.0))])
def test_absmc_k2_one_for_every_joint_or_one_per_joint(k2, want):
    """A number (or a list of one) is every joint's k2; a list of n is one per joint."""
    assert AbsmcGains(k2=k2).k2 == want


def test_absmc_k2_per_joint_sets_each_joints_adaptation_rate():
    """dphi_hat_i/dt = -(B^-1 s)_i / k2_i: a k2 per joint scales its own joint's rate only."""
    q, v, ref = next(random_cases(34))
    rates = []
    for k2 in ((2.0, 2.0), (2.0, 20.0)):
        ctrl = Controller(AbsmcGains(k2=k2, phi_hat_limit=1e9), torque_limit=NO_LIMIT)
        ctrl.update(0.0, q, v, ref)
        rates.append(ctrl.update(0.01, q, v, ref).phi_hat / 0.01)
    assert rates[0][0] == rates[1][0] and rates[0][1] != 0.0
    np.testing.assert_allclose(rates[1][1], rates[0][1] / 10.0, rtol=1e-12)


def test_indefinite_lyapunov_matrix_rejected():
    """
    Positive gains with M of eq. (56) indefinite are rejected.

    Per joint M is [[k1 + h lam^2, h lam - 1/2], [h lam - 1/2, h]], with determinant
    h (k1 + lam) - 1/4: small h and small k1 + lam make it indefinite.
    """
    gains = {'lam': (5.0, 0.1), 'k1': (50.0, 0.1), 'h': (3.0, 0.1)}
    with pytest.raises(ConfigError, match=r'eq\. \(56\)'):
        AbsmcGains(**gains)


def test_lyapunov_condition_matches_closed_form():
    """Acceptance equals h_i (k1_i + lam_i) > 1/4 for every joint, at random gains."""
    rng = np.random.default_rng(20)
    accepted = rejected = 0
    for _ in range(300):
        lam, k1, h = (tuple(10.0 ** rng.uniform(-2.0, 1.0, 2)) for _ in range(3))
        expect_ok = all(hi * (ki + li) > 0.25 for hi, ki, li in zip(h, k1, lam))
        try:
            AbsmcGains(lam=lam, k1=k1, h=h)
            ok = True
        except ConfigError:
            ok = False
        assert ok == expect_ok, (lam, k1, h)
        accepted, rejected = accepted + ok, rejected + (not ok)
    assert accepted > 30 and rejected > 30  # both branches exercised


def test_paper_gains_lyapunov_matrix_positive_definite():
    """The paper's lambda, k1, h give a positive definite M of eq. (56)."""
    m = AbsmcGains().lyapunov_matrix()
    np.testing.assert_allclose(m, m.T)
    assert np.linalg.eigvalsh(m).min() > 0.0


def test_controller_kind_validated():
    """An unknown controller type is rejected naming controller.type."""
    with pytest.raises(ConfigError, match=r'^controller\.type: must be one of \[.*\], got '
                                          r"'lqr'$"):
        ControllerConfig(kind='lqr')


def test_controller_config_is_frozen_and_pickles():
    """A config is a value: immutable, and it crosses a process boundary (spawned workers)."""
    config = ControllerConfig(kind='smc', torque_limit=[3, 4.5])
    assert config.torque_limit == (3.0, 4.5)
    assert pickle.loads(pickle.dumps(config)) == config
    with pytest.raises(FrozenInstanceError):
        config.kind = 'absmc'
    with pytest.raises(ConfigError, match=r'^torque_limit\[1\]: '):
        ControllerConfig(torque_limit=(1.0, -1.0))


def test_controller_config_holds_every_laws_gains_by_name():
    """Gains left out keep their defaults; another law's name or gains are one line."""
    gains = SmcGains(k=(9.0, 9.0))
    config = ControllerConfig(kind='smc', law_gains={'smc': gains})
    assert set(config.law_gains) == set(LAWS) and config.gains is gains
    assert config.law_gains['absmc'] == AbsmcGains()
    changed = config.with_gains('absmc', k2=(4.0, 5.0))
    assert changed.law_gains['absmc'].k2 == (4.0, 5.0) and changed.gains is gains
    assert config.law_gains['absmc'] == AbsmcGains()  # a value: the old one unchanged
    with pytest.raises(ConfigError, match=r"^controller: 'lqr' is no law of \[.*\]$"):
        ControllerConfig(law_gains={'lqr': gains})
    with pytest.raises(ConfigError, match=r'^controller\.absmc: expected AbsmcGains, got '
                                          r'SmcGains$'):
        ControllerConfig(law_gains={'absmc': gains})


def test_a_controller_takes_its_law_from_its_gains():
    """Controller(gains) runs the law whose gains they are; gains of no law are refused."""
    for law in LAWS.values():
        assert Controller(law.gains()).law is law
    with pytest.raises(ConfigError, match=r'^gains: Friction are the gains of no law'):
        Controller(Friction())


def test_make_controller_builds_each_kind():
    """make_controller returns the law named by ``kind`` with its gains."""
    for kind in LAWS:
        config = ControllerConfig(kind=kind)
        ctrl = make_controller(config)
        assert ctrl.law is LAWS[kind] and ctrl.gains is config.law_gains[kind]
        assert ctrl.name == ctrl.law.name == kind


@pytest.mark.parametrize('kind, stateful', [
    ('absmc', True), ('stsmc', True), ('computed_torque', False), ('smc', False),
    ('pd_gravity', False)])
def test_each_law_has_the_state_it_integrates(kind, stateful):
    """phi_hat (ABSMC) and z (STSMC) per joint; the other laws keep no state."""
    ctrl = make_controller(ControllerConfig(kind=kind))
    assert LAWS[kind].stateful == stateful
    assert ctrl.state == ctrl.rate == (0.0,) * (2 if stateful else 0)


def test_set_gains_checks_type_and_keeps_estimate():
    """set_gains rejects another law's gains and keeps phi_hat (bumpless)."""
    ctrl = Controller(AbsmcGains(), torque_limit=NO_LIMIT)
    q, v, ref = next(random_cases(21))
    ctrl.update(0.0, q, v, ref)
    ctrl.update(0.01, q, v, ref)
    before = ctrl.state
    assert np.any(np.array(before) != 0.0)
    with pytest.raises(ConfigError, match=r'^absmc: expected AbsmcGains$'):
        ctrl.set_gains(PdGravityGains())
    ctrl.set_gains(AbsmcGains(k2=20.0))
    assert ctrl.state == before


def test_skip_interval_integrates_nothing_and_keeps_the_estimate():
    """After skip_interval the next update integrates over no time; phi_hat and rate kept."""
    ctrl = Controller(AbsmcGains(), torque_limit=NO_LIMIT)
    cases = list(random_cases(23, n=4))
    for k, case in enumerate(cases[:3]):
        ctrl.update(0.01 * k, *case)
    before, rate = ctrl.state, ctrl.rate
    assert np.any(np.array(before) != 0.0) and np.any(np.array(rate) != 0.0)
    ctrl.skip_interval()
    assert ctrl.state == before and ctrl.rate == rate
    ctrl.update(5.0, *cases[3])  # 4.98 s after the last update, none of it integrated
    assert ctrl.state == before


def test_controller_torque_limit_error_names_the_field():
    """A controller built directly refuses a non-positive limit naming torque_limit[i]."""
    with pytest.raises(ConfigError, match=r'^torque_limit\[1\]: '):
        Controller(AbsmcGains(), torque_limit=(1.0, 0.0))


# --- the laws against their defining equations -------------------------------------------

def test_absmc_gives_ds_dt_equal_minus_h_s():
    """
    On its exact model with phi = phi_hat, ABSMC makes ds/dt = -h s, eq. (47)-(52).

    ds/dt = lam de1 + de2 = (lam + k1)(dq - dq_d) + (ddq - ddq_d) with ddq from the
    model's forward dynamics under tau - phi.
    """
    gains = AbsmcGains(lam=(5.0, 2.0), k1=(50.0, 30.0), h=(3.0, 7.0))
    lam, k1, h = (np.asarray(x) for x in (gains.lam, gains.k1, gains.h))
    rng = np.random.default_rng(22)
    for q, v, ref in random_cases(23):
        ctrl = Controller(gains, torque_limit=NO_LIMIT)
        phi = rng.uniform(-1.0, 1.0, 2)
        ctrl.state = tuple(phi.tolist())
        out = ctrl.update(0.0, q, v, ref)
        a = MODEL.forward_dynamics(q, v, out.tau - phi)
        ds = (lam + k1) * (v - ref.v) + (a - ref.a)
        np.testing.assert_allclose(ds, -h * out.s, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(out.e1, q - ref.q)
        np.testing.assert_allclose(out.e2, (v - ref.v) + k1 * (q - ref.q))
        np.testing.assert_allclose(out.s, lam * out.e1 + out.e2)


def test_absmc_one_step_simulation_reduces_s_at_rate_h():
    """One short step of the real plant: s(t + dt) = s(t) (1 - h dt) + O(dt^2)."""
    gains = AbsmcGains()
    ref_fn = SineReference()
    dt = 1e-6
    h = np.asarray(gains.h)
    for q, v, _ in random_cases(24, n=20):
        plant = PlantSimulator(PlantConfig(initial_position=q, initial_velocity=v))
        out = Controller(gains, torque_limit=NO_LIMIT).update(0.0, plant.q, plant.v,
                                                              ref_fn.sample(0.0))
        plant.step(0.0, dt, out.tau)
        s1 = Controller(gains).update(dt, plant.q, plant.v, ref_fn.sample(dt)).s
        # O(dt) term: measured |ds/dt + h s| / |h s| <= 1.5e-4 at dt = 1e-6.
        np.testing.assert_allclose((s1 - out.s) / dt, -h * out.s, rtol=1e-3, atol=1e-6)


def test_absmc_adaptation_step_is_euler_of_eq_54():
    """phi_hat advances by the elapsed time times -(1/k2) B^-T s of the previous instant."""
    gains = AbsmcGains(k2=4.0)
    q, v, ref = next(random_cases(25))
    ctrl = Controller(gains, torque_limit=NO_LIMIT)
    s0 = ctrl.update(1.0, q, v, ref).s
    out = ctrl.update(1.003, q, v, ref)
    expect = np.clip(-0.003 / 4.0 * np.linalg.solve(MODEL.inertia(q).T, s0), -2.0, 2.0)
    np.testing.assert_allclose(out.phi_hat, expect, rtol=1e-12)


def test_computed_torque_error_dynamics():
    """Computed torque on the exact model: ddq - ddq_d = -kd de - kp e."""
    gains = ComputedTorqueGains(kp=(100.0, 60.0), kd=(20.0, 12.0))
    for q, v, ref in random_cases(26):
        out = Controller(gains, torque_limit=NO_LIMIT).update(0.0, q, v, ref)
        a = MODEL.forward_dynamics(q, v, out.tau)
        np.testing.assert_allclose(a - ref.a, -np.asarray(gains.kd) * (v - ref.v)
                                   - np.asarray(gains.kp) * (q - ref.q), rtol=0, atol=1e-9)


def test_smc_reaching_law():
    """Boundary-layer SMC on the exact model: ds/dt = -k sat(s / width)."""
    gains = SmcGains(lam=(5.0, 3.0), k=(15.0, 9.0), boundary_layer=(0.05, 0.5))
    lam, k, w = (np.asarray(x) for x in (gains.lam, gains.k, gains.boundary_layer))
    for q, v, ref in random_cases(27):
        out = Controller(gains, torque_limit=NO_LIMIT).update(0.0, q, v, ref)
        a = MODEL.forward_dynamics(q, v, out.tau)
        s = (v - ref.v) + lam * (q - ref.q)
        np.testing.assert_allclose(out.s, s)
        np.testing.assert_allclose((a - ref.a) + lam * (v - ref.v),
                                   -k * np.clip(s / w, -1.0, 1.0), rtol=0, atol=1e-9)


def test_pd_gravity_law():
    """PD + gravity: tau = -kp e - kd de + g(q)."""
    gains = PdGravityGains(kp=(30.0, 10.0), kd=(3.0, 1.0))
    for q, v, ref in random_cases(28):
        out = Controller(gains, torque_limit=NO_LIMIT).update(0.0, q, v, ref)
        np.testing.assert_allclose(out.tau, -np.asarray(gains.kp) * (q - ref.q)
                                   - np.asarray(gains.kd) * (v - ref.v) + MODEL.gravity(q),
                                   rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize('kind', KINDS)
def test_gravity_compensation_false_drops_g(kind):
    """With gravity_compensation=False the torque is exactly g(q) lower."""
    with_g, without = unlimited(kind), unlimited(kind, gravity_compensation=False)
    for q, v, ref in random_cases(29, n=20):
        with_g.reset()
        without.reset()
        diff = with_g.update(0.0, q, v, ref).tau - without.update(0.0, q, v, ref).tau
        np.testing.assert_allclose(diff, MODEL.gravity(q), rtol=0, atol=1e-12)


# --- adaptation in closed loop -------------------------------------------------------------

def test_phi_hat_converges_to_constant_disturbance(paper):
    """
    With a constant load torque and no friction or contact, phi_hat -> phi (eq. (54) sign).

    Measured: |phi_hat - phi| is 0.16 N m at 0.5 s and 5e-4 N m at 4 s (k2 = 10); the
    opposite sign of the adaptive law diverges.
    """
    phi = (0.3, -0.2)
    scenario = replace(paper, duration=4.0,
                       plant=replace(paper.plant, friction=Friction(), tip_force=(0.0, 0.0)),
                       disturbance=DisturbanceConfig(torque=DisturbanceSet(step=Step(0.0, phi))))
    run = simulate(scenario)
    np.testing.assert_allclose(run.phi, np.tile(phi, (len(run.t), 1)), atol=1e-15)
    err = np.abs(run.phi_hat - run.phi).max(axis=1)
    early, late = err[np.searchsorted(run.t, 0.5)], err[-1]
    assert late < 0.01
    assert late < 0.1 * early
    assert np.abs(run.e1[run.t >= 3.0]).max() < 1e-3


def test_phi_hat_projection_bound():
    """phi_hat never leaves [-phi_hat_limit, phi_hat_limit], and reaches it under load."""
    gains = AbsmcGains(phi_hat_limit=0.7, k2=1.0)
    ctrl = Controller(gains, torque_limit=NO_LIMIT)
    ref = ReferenceSample(np.zeros(2), np.zeros(2), np.zeros(2))
    q, v = np.array([1.0, -1.0]), np.zeros(2)
    seen = []
    for k in range(200):
        seen.append(ctrl.update(k * 1e-3, q, v, ref).phi_hat)
    seen = np.array(seen)
    assert np.abs(seen).max() <= 0.7
    np.testing.assert_allclose(np.abs(seen[-1]), [0.7, 0.7])


@pytest.mark.parametrize('kind, bound', [('absmc', (2e-3, 1e-3)), ('smc', (2e-3, 2e-3)),
                                         ('computed_torque', (0.02, 0.03)),
                                         ('pd_gravity', (0.02, 0.005))])
def test_each_controller_tracks_paper_reference(paper, kind, bound):
    """
    Closed loop on the paper's plant (friction, contact): |e1| after 2 s below bound.

    Bounds are about twice the measured 4 s run (absmc 6.3e-4 / 1.3e-4, smc 5.9e-4 /
    9.3e-4, computed torque 8.8e-3 / 1.4e-2, PD + g 9.2e-3 / 2.1e-3 rad); the baselines
    without an integral or estimate keep an offset from friction and the tip force.
    Holding still would leave errors of the 0.5 rad amplitude.
    """
    run = simulate(paper, controller=kind)
    assert np.all(np.isfinite(run.q))
    late = np.abs(run.e1[run.t >= 2.0]).max(axis=0)
    assert np.all(late < np.asarray(bound)), late
    assert np.abs(run.e1).max() < 0.05


# --- torque saturation ------------------------------------------------------------------

def test_default_torque_limit_is_the_urdf_effort_limit():
    """The controllers saturate at the effort limits written in urdf/twolink.urdf."""
    root = ET.parse(ROOT / 'urdf' / 'twolink.urdf').getroot()
    urdf = tuple(float(root.find(f"joint[@name='{name}']/limit").get('effort'))
                 for name in ('joint1', 'joint2'))
    assert urdf == URDF_EFFORT_LIMITS == ControllerConfig().torque_limit


@pytest.mark.parametrize('bad', [(10.0, 0.0), (-1.0, 5.0), (10.0, NAN), (INF, 5.0), (1.0,)])
def test_torque_limit_validated(bad):
    """A torque limit must be two finite values > 0, named in the error."""
    with pytest.raises(ConfigError, match='torque_limit'):
        ControllerConfig(torque_limit=bad)


@pytest.mark.parametrize('kind', KINDS)
def test_torque_saturated_and_flagged(kind):
    """The output is the unsaturated law clipped to the limit; flags mark clipped joints."""
    limit = np.array([0.5, 0.2])
    clipped = make_controller(ControllerConfig(kind=kind, torque_limit=tuple(limit)))
    free = unlimited(kind)
    flagged = 0
    for q, v, ref in random_cases(32, n=50):
        clipped.reset()
        free.reset()
        a, b = clipped.update(0.0, q, v, ref), free.update(0.0, q, v, ref)
        np.testing.assert_array_equal(a.tau, np.clip(b.tau, -limit, limit))
        np.testing.assert_array_equal(a.saturated, np.abs(b.tau) > limit)
        assert not b.saturated.any()
        flagged += int(a.saturated.sum())
    assert 0 < flagged < 100  # both branches seen


def test_a_torque_exactly_at_the_limit_is_not_saturated():
    """Saturated means the law asked for more than the limit; exactly the limit is not."""
    ctrl = make_controller(ControllerConfig(
        kind='pd_gravity', law_gains={'pd_gravity': PdGravityGains(kp=(2.0, 4.0), kd=(1.0, 1.0))},
        gravity_compensation=False, torque_limit=(1.0, 2.0)))
    zero = np.zeros(2)
    out = ctrl.update(0.0, zero, zero, ReferenceSample(np.array([0.5, 0.5]), zero, zero))
    np.testing.assert_array_equal(out.tau, [1.0, 2.0])  # -kp e, exactly the limits
    np.testing.assert_array_equal(out.saturated, [False, False])


def test_absmc_adaptation_frozen_while_saturated():
    """After a saturated step phi_hat does not move (conditional integration)."""
    q, v, ref = next(random_cases(33))
    tight = Controller(AbsmcGains(), torque_limit=(1e-3, 1e-3))
    assert tight.update(0.0, q, v, ref).saturated.all()
    np.testing.assert_array_equal(tight.update(0.01, q, v, ref).phi_hat, [0.0, 0.0])
    free = Controller(AbsmcGains(), torque_limit=NO_LIMIT)
    free.update(0.0, q, v, ref)
    assert np.all(free.update(0.01, q, v, ref).phi_hat != 0.0)


# --- the float path against the laws in numpy form -------------------------------------

# The numpy form of each law function of the package (a law registered with one of them,
# as test/sixth_law.py does, is checked against its form).
NUMPY_FORMS = {LAWS[name].output: name for name in
               ('absmc', 'stsmc', 'smc', 'computed_torque', 'pd_gravity')}


def numpy_law(kind, gains, arm, gravity_compensation, limit, steps):
    """
    Yield the outputs of law ``kind`` over ``steps`` of (t, q, v, ref), evaluated in numpy.

    Written from the class docstrings (eq. (44)-(54) for ABSMC) with the model's array
    forms B(q), C(q, dq) dq, g(q), independently of ``Controller.update``. ``arm`` is
    the paper arm's ``ArmParameters`` or a model of n joints (``UrdfModel``).
    """
    model = TwoLinkModel(arm) if isinstance(arm, ArmParameters) else arm
    form = NUMPY_FORMS.get(LAWS[kind].output)
    if form is None:
        pytest.fail(f'{kind}: its law has no numpy form here: add one to numpy_law')
    limit = np.asarray(limit)
    state, rate, last = np.zeros(model.n), np.zeros(model.n), None
    for t, q, v, ref in steps:
        q, v, q_d, v_d, a_d = (np.asarray(x, float) for x in (q, v, ref.q, ref.v, ref.a))
        dt = 0.0 if last is None else t - last
        last = t
        B, cv = model.inertia(q), model.coriolis_torque(q, v)
        g = model.gravity(q) if gravity_compensation else np.zeros(model.n)
        e, de = q - q_d, v - v_d
        phi_hat = np.zeros(model.n)
        if form == 'absmc':
            lam, k1, h = (np.asarray(x) for x in (gains.lam, gains.k1, gains.h))
            state = np.clip(state + dt * rate, -gains.phi_hat_limit, gains.phi_hat_limit)
            phi_hat = state
            e2 = de + k1 * e
            s = lam * e + e2
            tau = B @ (a_d - (k1 + lam) * de - h * s) + cv + g + phi_hat
            rate = -np.linalg.solve(B.T, s) / gains.k2
        elif form == 'stsmc':
            lam, alpha, beta = (np.asarray(x) for x in (gains.lam, gains.alpha, gains.beta))
            state = state + dt * rate
            e2, s = de, de + lam * e
            tau = B @ (a_d - lam * de - alpha * np.sqrt(np.abs(s)) * np.sign(s) + state) + cv + g
            phi_hat = B @ state
            rate = -beta * np.sign(s)
        elif form == 'smc':
            lam, k, w = (np.asarray(x) for x in (gains.lam, gains.k, gains.boundary_layer))
            e2, s = de, de + lam * e
            tau = B @ (a_d - lam * de - k * np.clip(s / w, -1.0, 1.0)) + cv + g
        else:
            kp, kd = np.asarray(gains.kp), np.asarray(gains.kd)
            e2, s = de, de + (kp / kd) * e
            if form == 'computed_torque':
                tau = B @ (a_d - kd * de - kp * e) + cv + g
            else:
                tau = -kp * e - kd * de + g
        saturated = np.abs(tau) > limit
        if saturated.any():
            rate = np.zeros(model.n)  # conditional integration (laws with a state)
        yield np.clip(tau, -limit, limit), e, e2, s, phi_hat.copy(), saturated


def varied_gains(kind, ramp):
    """Return law ``kind``'s default gains made different per joint: each times ``ramp``."""
    defaults = LAWS[kind].gains()
    return replace(defaults, **{f.name: tuple(getattr(defaults, f.name)[0] * np.asarray(ramp))
                                for f in fields(defaults)
                                if isinstance(getattr(defaults, f.name), tuple)})


def median_limit(kind, gains, arm, gravity_compensation, steps) -> tuple:
    """Return each joint's median |tau| of the unsaturated law: about half of them clip."""
    free = numpy_law(kind, gains, arm, gravity_compensation, (1e9,) * len(steps[0][1]), steps)
    return tuple(np.median(np.abs([out[0] for out in free]), axis=0))


# Gains chosen per law (ABSMC's estimate reaches its bound); a law not listed runs with
# varied_gains.
FLOAT_PATH_GAINS = {
    'absmc': AbsmcGains(lam=(5.0, 2.0), k1=(50.0, 30.0), h=(3.0, 7.0), k2=(0.5, 2.0),
                        phi_hat_limit=0.3),
    'computed_torque': ComputedTorqueGains(kp=(100.0, 60.0), kd=(20.0, 12.0)),
    'smc': SmcGains(lam=(5.0, 3.0), k=(15.0, 9.0), boundary_layer=(0.05, 0.5)),
    'pd_gravity': PdGravityGains(kp=(30.0, 10.0), kd=(3.0, 1.0)),
    'stsmc': StsmcGains(lam=(5.0, 3.0), alpha=(15.0, 9.0), beta=(200.0, 120.0))}
# (mass scale of the controller's model, gravity compensation, saturating)
FLOAT_PATH_SETUPS = [(1.0, True, False), (1.3, False, True), (0.7, True, True)]


def random_steps(seed, n=300):
    """Seeded (t, q, v, ref) with random elapsed times; inputs as arrays, lists or tuples."""
    rng = np.random.default_rng(seed)
    t = 0.0
    for k, (q, v, ref) in enumerate(random_cases(seed, n)):
        t += rng.choice([0.0, 1e-3, rng.uniform(0.0, 0.05)])
        if k % 3 == 1:
            q, v = q.tolist(), tuple(v)
        elif k % 3 == 2:
            ref = ReferenceSample(ref.q.tolist(), tuple(ref.v), ref.a.tolist())
        yield t, q, v, ref


@pytest.mark.parametrize('kind', KINDS)
@pytest.mark.parametrize('mass_scale, gravity_compensation, saturating', FLOAT_PATH_SETUPS)
def test_update_equals_numpy_form_of_each_law(kind, mass_scale, gravity_compensation,
                                              saturating):
    """
    ``update`` (Python floats) equals the numpy evaluation of the law to 1e-12.

    Over 300 seeded random states, references and elapsed times per setup, with a
    mass-scaled controller model, without gravity compensation, and with a torque limit
    that clips about half of the torques; ABSMC's estimate also reaches its bound.
    """
    gains = FLOAT_PATH_GAINS.get(kind) or varied_gains(kind, (1.0, 0.6))
    arm = ArmParameters().with_mass_scale(mass_scale)
    steps = list(random_steps(40))
    limit = (median_limit(kind, gains, arm, gravity_compensation, steps) if saturating
             else NO_LIMIT)
    ctrl = make_controller(ControllerConfig(kind=kind, law_gains={kind: gains}, model=arm,
                                            gravity_compensation=gravity_compensation,
                                            torque_limit=limit))
    expected = numpy_law(kind, gains, arm, gravity_compensation, limit, steps)
    clipped = projected = 0
    for (t, q, v, ref), want in zip(steps, expected):
        out = ctrl.update(t, q, v, ref)
        got = (out.tau, out.e1, out.e2, out.s, out.phi_hat)
        for name, a, b in zip(('tau', 'e1', 'e2', 's', 'phi_hat'), got, want):
            assert isinstance(a, np.ndarray) and a.shape == (2,) and a.dtype == float, name
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12, err_msg=name)
        assert out.saturated.dtype == bool
        np.testing.assert_array_equal(out.saturated, want[5])
        clipped += int(out.saturated.sum())
        projected += int(np.any(np.abs(out.phi_hat) == gains.phi_hat_limit)
                         if kind == 'absmc' else 0)
    assert 60 < clipped < 540 if saturating else clipped == 0  # of 600 joint torques
    if kind == 'absmc':
        assert projected > 0 and np.abs(ctrl.state).max() <= gains.phi_hat_limit


# --- n joints: the same laws on a URDF model --------------------------------------------

URDF = ROOT / 'urdf'


def n_joint_gains(kind, n):
    """Per-joint gains of law ``kind`` for n joints, different on every joint."""
    ramp = np.linspace(1.0, 2.0, n)
    two = {'absmc': AbsmcGains(lam=tuple(5.0 * ramp), k1=tuple(40.0 * ramp), h=tuple(3.0 / ramp),
                               k2=tuple(0.5 * ramp), phi_hat_limit=0.3),
           'computed_torque': ComputedTorqueGains(kp=tuple(100.0 * ramp), kd=tuple(20.0 * ramp)),
           'smc': SmcGains(lam=tuple(5.0 * ramp), k=tuple(15.0 / ramp),
                           boundary_layer=tuple(0.05 * ramp)),
           'pd_gravity': PdGravityGains(kp=tuple(30.0 * ramp), kd=tuple(3.0 * ramp)),
           'stsmc': StsmcGains(lam=tuple(4.0 * ramp), alpha=tuple(3.0 * ramp),
                               beta=tuple(20.0 * ramp))}
    return two[kind] if kind in two else varied_gains(kind, ramp)


def n_joint_steps(seed, n, count=200):
    """Seeded (t, q, v, ref) for n joints with random elapsed times."""
    rng = np.random.default_rng(seed)
    t = 0.0
    for _ in range(count):
        t += rng.choice([0.0, 1e-3, rng.uniform(0.0, 0.05)])
        ref = ReferenceSample(*(rng.uniform(-1.0, 1.0, n) for _ in range(3)))
        yield t, rng.uniform(-np.pi, np.pi, n), rng.uniform(-2.0, 2.0, n), ref


@pytest.fixture(scope='module', params=['ur5', 'panda'])
def urdf_arm(request):
    """Return the UrdfModel of a shipped 6- or 7-joint arm."""
    from twolink_ros.core.urdf_model import UrdfModel
    return UrdfModel(URDF / f'{request.param}.urdf')


@pytest.mark.parametrize('kind', KINDS)
@pytest.mark.parametrize('gravity_compensation, saturating', [(True, False), (False, True)])
def test_n_joint_update_equals_numpy_form_of_each_law(urdf_arm, kind, gravity_compensation,
                                                      saturating):
    """
    Every law on a 6- and a 7-joint URDF model equals its numpy matrix form to 1e-9.

    The law text is the one the paper's arm runs; here B, C dq and g come from Pinocchio
    and B^-1 s from the n-joint solve. The limit is each joint's median |tau| of the
    unsaturated run, so about half the torques clip and ABSMC's state freezes.
    """
    n = urdf_arm.n
    gains = n_joint_gains(kind, n)
    steps = list(n_joint_steps(50 + n, n))
    limit = (1e9,) * n
    if saturating:
        free = numpy_law(kind, gains, urdf_arm, gravity_compensation, limit, steps)
        limit = tuple(np.median(np.abs([out[0] for out in free]), axis=0))
    ctrl = make_controller(ControllerConfig(kind=kind, law_gains={kind: gains},
                                            torque_limit=limit), model=urdf_arm)
    ctrl.gravity_compensation = gravity_compensation
    clipped = 0
    for (t, q, v, ref), want in zip(steps, numpy_law(kind, gains, urdf_arm,
                                                     gravity_compensation, limit, steps)):
        out = ctrl.update(t, q, v, ref)
        for name, a, b in zip(('tau', 'e1', 'e2', 's', 'phi_hat'),
                              (out.tau, out.e1, out.e2, out.s, out.phi_hat), want):
            assert a.shape == (n,), name
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9, err_msg=name)
        np.testing.assert_array_equal(out.saturated, want[5])
        clipped += int(out.saturated.sum())
    assert 0.3 * n * len(steps) < clipped < 0.7 * n * len(steps) if saturating else clipped == 0


def test_n_joint_gains_and_limit_must_match_the_model(urdf_arm):
    """A gain or torque limit with another length than the model's joints is named."""
    n = urdf_arm.n
    with pytest.raises(ConfigError, match=rf'^absmc\.lam: expected {n} values .* got 2$'):
        make_controller(ControllerConfig(), model=urdf_arm)
    with pytest.raises(ConfigError, match=rf'^torque_limit: expected {n} values, got 2$'):
        make_controller(ControllerConfig(law_gains={'absmc': n_joint_gains('absmc', n)}),
                        model=urdf_arm)
    ctrl = make_controller(ControllerConfig(law_gains={'absmc': n_joint_gains('absmc', n)},
                                            torque_limit=(1.0,) * n), model=urdf_arm)
    with pytest.raises(ConfigError, match=r'^absmc\.lam: expected'):
        ctrl.set_gains(AbsmcGains())
    with pytest.raises(InputError, match=rf'^q: expected {n} values, got shape \(2,\)$'):
        ctrl.update(0.0, np.zeros(2), np.zeros(n), ReferenceSample(*np.zeros((3, n))))


def test_n_joint_safe_torque_holds_the_urdf_gravity(urdf_arm):
    """The safe command of an n-joint arm: its gravity torque, damped, clipped, finite."""
    from twolink_ros.core.safety import safe_torque, SafetyConfig
    n, q, v = urdf_arm.n, np.linspace(-1.0, 1.0, urdf_arm.n), np.linspace(0.5, -0.5, urdf_arm.n)
    limit = np.full(n, 1e9)
    gravity = safe_torque(SafetyConfig(safe_mode='gravity'), urdf_arm, q, v, limit)
    np.testing.assert_allclose(gravity, urdf_arm.gravity(q), rtol=0, atol=1e-12)
    damped = safe_torque(SafetyConfig(safe_mode='damping', safe_damping=2.0), urdf_arm, q, v,
                         limit)
    np.testing.assert_allclose(damped, urdf_arm.gravity(q) - 2.0 * v, rtol=0, atol=1e-12)
    small = np.full(n, 0.5)
    assert np.all(np.abs(safe_torque(SafetyConfig(safe_mode='gravity'), urdf_arm, q, v,
                                     small)) <= small)
    assert safe_torque(SafetyConfig(), urdf_arm, None, None, limit).tolist() == [0.0] * n


@pytest.mark.parametrize('n', [2, 3, 7])
def test_matvec_and_solve_on_floats_and_lanes(n):
    """B x and B^-1 s of the laws equal numpy's, on floats and per lane of lane arrays."""
    from twolink_ros.core.controllers import matvec, solve_symmetric
    rng = np.random.default_rng(n)
    lanes = 5
    a = rng.normal(size=(lanes, n, n))
    b = a @ a.transpose(0, 2, 1) + n * np.eye(n)  # symmetric positive definite per lane
    x = rng.normal(size=(lanes, n))
    rows = [[b[:, i, j] for j in range(n)] for i in range(n)]
    got_mv = np.array(matvec(rows, list(x.T))).T
    got_solve = np.array(solve_symmetric(rows, list(x.T))).T
    for lane in range(lanes):
        np.testing.assert_allclose(got_mv[lane], b[lane] @ x[lane], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(got_solve[lane], np.linalg.solve(b[lane], x[lane]),
                                   rtol=1e-10, atol=1e-12)
        floats = b[lane].tolist(), x[lane].tolist()
        np.testing.assert_allclose(matvec(*floats), b[lane] @ x[lane], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(solve_symmetric(*floats), np.linalg.solve(b[lane], x[lane]),
                                   rtol=1e-10, atol=1e-12)


def test_lyapunov_check_for_n_joints():
    """Eq. (56) for n joints: M is 2n x 2n, and one bad joint of seven is rejected."""
    good = n_joint_gains('absmc', 7)
    assert good.lyapunov_matrix().shape == (14, 14)
    lam, k1, h = list(good.lam), list(good.k1), list(good.h)
    lam[4], k1[4], h[4] = 0.1, 0.1, 0.1  # h (k1 + lam) = 0.02 < 1/4
    with pytest.raises(ConfigError, match=r'eq\. \(56\)'):
        AbsmcGains(lam=lam, k1=k1, h=h)


@pytest.mark.parametrize('cls, given, message', [
    (AbsmcGains, {'lam': (5.0,) * 7}, r'^absmc\.lam: expected 2 values like k1, h, got 7$'),
    (AbsmcGains, {'lam': (1.0, 2.0, 3.0), 'h': (1.0, 2.0, 3.0)},
     r'^absmc\.k1: expected 3 values like lam, h, got 2$'),
    (ComputedTorqueGains, {'kp': (1.0,)},
     r'^computed_torque\.kp: expected 2 values like kd, got 1$')])
def test_gain_lengths_disagreeing_are_named(cls, given, message):
    """
    All per-joint gains of a law have one length n, that of most of them; the rest are named.

    A tie goes to the fields left at their defaults (what the user did not type).
    """
    with pytest.raises(ConfigError, match=message):
        cls(**given)


@pytest.mark.parametrize('kind', KINDS)
def test_replaced_gains_model_and_limit_take_effect(kind):
    """
    The float constants are cached per object; each replacement is used at once.

    Gains (set_gains), model, gravity compensation and torque limit are swapped one at a
    time, each followed by two steps compared with the numpy form of the law.
    """
    ctrl = unlimited(kind)
    steps = list(random_steps(41, n=3))
    setup = {'gains': ctrl.gains, 'arm': ArmParameters(), 'gravity_compensation': True,
             'limit': NO_LIMIT}
    gains = FLOAT_PATH_GAINS.get(kind) or varied_gains(kind, (1.0, 0.6))
    arm = ArmParameters(m2=0.3, I2=0.03)
    changes = [('gains', gains), ('arm', arm), ('gravity_compensation', False),
               ('limit', median_limit(kind, gains, arm, False, steps))]
    for key, value in changes:
        ctrl.update(*steps[0])  # fills the cache before the change
        setup[key] = value
        if key == 'gains':
            ctrl.set_gains(value)
        elif key == 'arm':
            ctrl.model = TwoLinkModel(value)
        elif key == 'gravity_compensation':
            ctrl.gravity_compensation = value
        else:
            ctrl.torque_limit = np.asarray(value)
        ctrl.reset()
        want = numpy_law(kind, setup['gains'], setup['arm'], setup['gravity_compensation'],
                         setup['limit'], steps[1:])
        for step, (tau, *_, saturated) in zip(steps[1:], want):
            out = ctrl.update(*step)
            np.testing.assert_allclose(out.tau, tau, rtol=1e-12, atol=1e-12, err_msg=key)
            np.testing.assert_array_equal(out.saturated, saturated, err_msg=key)
        ctrl.reset()


# --- bad inputs -----------------------------------------------------------------------------

def _state(ctrl):
    return ctrl._last_t, ctrl.state, ctrl.rate


BAD_INPUTS = {
    'nan q': lambda q, v, ref: ((NAN, q[1]), v, ref),
    'inf dq': lambda q, v, ref: (q, (v[0], INF), ref),
    'short q': lambda q, v, ref: (q[:1], v, ref),
    'long dq': lambda q, v, ref: (q, np.append(v, 0.0), ref),
    'nan ddq_d': lambda q, v, ref: (q, v, replace(ref, a=np.array([0.0, NAN]))),
    'matrix q_d': lambda q, v, ref: (q, v, replace(ref, q=np.zeros((2, 2)))),
}


@pytest.mark.parametrize('kind', KINDS)
@pytest.mark.parametrize('bad', sorted(BAD_INPUTS))
def test_bad_input_rejected_state_unchanged(kind, bad):
    """
    Non-finite or misshapen inputs raise InputError and leave the controller as it was.

    The proof that the state is unchanged: the following good steps give exactly the
    outputs of a controller that never saw the bad input.
    """
    cases = list(random_cases(30, n=4))
    ctrl, twin = (make_controller(ControllerConfig(kind=kind)) for _ in range(2))
    for k, (q, v, ref) in enumerate(cases[:2]):
        ctrl.update(0.001 * k, q, v, ref)
        twin.update(0.001 * k, q, v, ref)
    before = _state(ctrl)
    with pytest.raises(InputError):
        ctrl.update(0.002, *BAD_INPUTS[bad](*cases[2]))
    after = _state(ctrl)
    assert before[0] == after[0]
    np.testing.assert_array_equal(before[1], after[1])
    np.testing.assert_array_equal(before[2], after[2])
    for k, (q, v, ref) in enumerate(cases[2:], start=2):
        a, b = ctrl.update(0.001 * k, q, v, ref), twin.update(0.001 * k, q, v, ref)
        np.testing.assert_array_equal(a.tau, b.tau)
        np.testing.assert_array_equal(a.phi_hat, b.phi_hat)


@pytest.mark.parametrize('kind', KINDS)
def test_time_going_backwards_rejected_state_unchanged(kind):
    """A stamp earlier than the last one raises InputError; the state is kept."""
    cases = list(random_cases(31, n=3))
    ctrl = make_controller(ControllerConfig(kind=kind))
    ctrl.update(1.0, *cases[0])
    ctrl.update(1.01, *cases[1])
    before = _state(ctrl)
    with pytest.raises(InputError, match=r'^time went backwards: 1\.005 < 1\.01$'):
        ctrl.update(1.005, *cases[2])
    after = _state(ctrl)
    assert before[0] == after[0] == 1.01
    np.testing.assert_array_equal(before[1], after[1])
    np.testing.assert_array_equal(before[2], after[2])


BAD_VALUES = {'nan list': [NAN, 0.1], 'inf array': np.array([0.1, -INF]),
              'three': (0.1, 0.2, 0.3), 'matrix': np.zeros((2, 2)), 'scalar': 0.1}


@pytest.mark.parametrize('kind', KINDS)
@pytest.mark.parametrize('name', ['q', 'dq', 'q_d', 'dq_d', 'ddq_d'])
@pytest.mark.parametrize('bad', sorted(BAD_VALUES))
def test_bad_input_named_and_state_unchanged(kind, name, bad):
    """Each input field: a non-finite or misshapen value raises InputError naming it."""
    ctrl = make_controller(ControllerConfig(kind=kind))
    (t0, *good0), (t1, *good1), (_, q, v, ref) = random_steps(42, n=3)
    ctrl.update(t0, *good0)
    ctrl.update(t1 + 0.01, *good1)
    before = _state(ctrl)
    value = BAD_VALUES[bad]
    args = {'q': (value, v, ref), 'dq': (q, value, ref),
            'q_d': (q, v, replace(ref, q=value)), 'dq_d': (q, v, replace(ref, v=value)),
            'ddq_d': (q, v, replace(ref, a=value))}[name]
    with pytest.raises(InputError, match=rf'^{name}: '):
        ctrl.update(t1 + 0.02, *args)
    after = _state(ctrl)
    assert before[0] == after[0] == t1 + 0.01
    np.testing.assert_array_equal(before[1], after[1])
    np.testing.assert_array_equal(before[2], after[2])


# --- super-twisting SMC, added through the registry --------------------------------------------

def test_stsmc_law_is_its_vector_form():
    """Check tau = B (ddq_d - lam de - alpha |s|^1/2 sgn s + z) + C dq + g, dz/dt = -beta sgn s."""
    gains = StsmcGains(lam=(4.0, 6.0), alpha=(3.0, 5.0), beta=(20.0, 30.0))
    arm = ArmParameters().with_mass_scale(1.2)
    model = TwoLinkModel(arm)
    ctrl = make_controller(ControllerConfig(kind='stsmc', law_gains={'stsmc': gains}, model=arm,
                                            torque_limit=NO_LIMIT))
    lam, alpha, beta = (np.asarray(x) for x in (gains.lam, gains.alpha, gains.beta))
    z, last, rate = np.zeros(2), None, np.zeros(2)
    for t, q, v, ref in random_steps(43, n=60):
        q, v = np.asarray(q, float), np.asarray(v, float)
        z = z + (0.0 if last is None else t - last) * rate
        e, de = q - np.asarray(ref.q), v - np.asarray(ref.v)
        s = de + lam * e
        a = np.asarray(ref.a) - lam * de - alpha * np.sqrt(np.abs(s)) * np.sign(s) + z
        b = model.inertia(q)
        tau = b @ a + model.coriolis_torque(q, v) + model.gravity(q)
        out = ctrl.update(t, q, v, ref)
        np.testing.assert_allclose(out.tau, tau, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out.s, s, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out.phi_hat, b @ z, rtol=1e-12, atol=1e-12)
        rate, last = -beta * np.sign(s), t


def test_stsmc_freezes_its_integral_while_saturated():
    """Conditional integration holds for every law with state: z stops while clipped."""
    cfg = ControllerConfig(kind='stsmc', torque_limit=(1e-3, 1e-3))
    ctrl = make_controller(cfg)
    q, v, ref = np.array([0.5, -0.5]), np.zeros(2), ReferenceSample(
        np.zeros(2), np.zeros(2), np.zeros(2))
    for k in range(5):
        out = ctrl.update(k * 1e-3, q, v, ref)
        assert out.saturated.all()
    assert ctrl.state == (0.0, 0.0)


def test_stsmc_tracks_the_paper_scenario():
    """Offline, the paper run under STSMC converges: |e1| < 0.06 rad after 3 s (pulse incl.)."""
    sc = load_scenario(PAPER)
    run = simulate(replace(sc, duration=8.0), 'stsmc')
    assert run.controller == 'stsmc'
    assert np.abs(run.e1[run.t > 3.0]).max() < 0.06
    assert np.abs(run.e1[run.t > 7.0]).max() < 0.01


def test_registry_feeds_the_schema_and_the_command_line():
    """Each law of LAWS is a controller type, has its gains in the params schema, in the cli."""
    import argparse
    from twolink_ros.cli import run, sim, sweep
    from twolink_ros.core import builders
    from twolink_ros.core import params
    type_spec = next(spec for spec in params.CONTROLLER if spec.name == 'type')
    assert tuple(type_spec.choices) == tuple(LAWS)  # what the validator and ROS accept
    for command in (run, sim, sweep):  # each command takes every law, and nothing else
        parser = argparse.ArgumentParser(exit_on_error=False)
        command.add_arguments(parser)
        for name in LAWS:
            assert parser.parse_args(['x.yaml', '--controller', name]).controller == name
        with pytest.raises(argparse.ArgumentError):
            parser.parse_args(['x.yaml', '--controller', 'pid'])
    names = {spec.name for spec in params.CONTROLLER}
    for name, law in LAWS.items():
        assert {f'{name}.{gain}' for gain, _ in law.params} <= names
        values = {f'{name}.{gain}': getattr(law.gains(), gain) for gain, _ in law.params}
        assert builders.gains_from_params(values, name) == law.gains()


def test_twolink_sim_runs_the_registered_stsmc(capsys):
    """``twolink sim --controller stsmc`` runs offline: exit 0, its metrics as JSON."""
    import json
    from twolink_ros.cli.main import main
    assert main(['sim', str(PAPER), '--controller', 'stsmc', '--duration', '0.5',
                 '--json']) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics['joint1']['max_abs_error'] < 0.05


REGISTERED = """
from dataclasses import replace
import sixth_law
from twolink_ros.cli import paramdoc
from twolink_ros.core import builders
from twolink_ros.core import params
from twolink_ros.core.simulation import simulate
from twolink_ros.formats.params_file import load_scenario
from twolink_ros.ros import launch_plan
name = sixth_law.NAME
assert name in params.CONTROLLER_TYPES
specs = {s.name: s for s in params.CONTROLLER}
assert specs[name + '.kp'].description == 'proportional gain of the test law [N m/rad]'
assert '| `pd_sixth.kd` | double_array | [2, 2] |' in paramdoc.markdown()
assert name in launch_plan.ARGUMENTS['controller'][1]
paper = load_scenario('config/paper.yaml')
run = simulate(replace(paper, duration=0.05, controller=replace(paper.controller, kind=name)))
assert run.controller == name and abs(run.e1).max() < 1.0
from twolink_ros.cli.main import main
assert main(['sweep', 'config/paper.yaml', '--controller', name, '--gain', name + '.kp@2', '10',
             '30', '2', '--duration', '0.2', '--settle', '0.1', '--quiet', '--workers', '1']) == 0
"""


def test_a_law_registered_in_a_test_is_picked_up():
    """
    One Law in LAWS (test/sixth_law.py) is a whole law: schema, docs, launch, runs, tests.

    In other processes (the registry of this one keeps the package's five): the
    parameter schema declares its gains with their descriptions, the parameter reference
    and the launch argument list it, a scenario runs with it, `twolink sweep --gain`
    sweeps one of its gains, and the law-generic tests of the controller, the control
    step and the batch (its gains varied per lane among them) run on it and pass.
    """
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(
        [str(ROOT / 'test'), os.environ.get('PYTHONPATH', '')])}
    check = subprocess.run([sys.executable, '-c', REGISTERED], cwd=ROOT, env=env,
                           capture_output=True, text=True, timeout=120)
    assert check.returncode == 0, check.stderr
    files = [Path(__file__).name, 'test_controller_step.py', 'test_batch.py']
    tests = subprocess.run(
        [sys.executable, '-m', 'pytest', '-v', '-n', '0', '-p', 'sixth_law', '-p',
         'no:cacheprovider', '-k', 'pd_sixth', *files],
        cwd=ROOT / 'test', env=env, capture_output=True, text=True, timeout=300)
    assert tests.returncode == 0, tests.stdout[-3000:]
    for name in files:  # each file's law-generic tests ran on it
        assert re.search(rf'^{name}::\S+pd_sixth\S* PASSED', tests.stdout, re.M), name
    assert re.search(r'^test_batch.py::test_every_gain_of_every_law\S+pd_sixth\S* PASSED',
                     tests.stdout, re.M)
    assert 'pd_sixth' not in LAWS
