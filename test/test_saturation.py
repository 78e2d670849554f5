"""
Anti-windup with a stalled joint, offline on the core objects; and core/safety.py.

The stall: the plant's joint 2 is locked at 0 rad (a brake or a hard stop: after every
step its position and velocity are reset), while the reference moves it to 1 rad
(a quintic over 1 s, then held). The error on joint 2 cannot shrink, so the adaptive law
(54) integrates a constant s into phi_hat. At 1 kHz over 10 s locked (measured):

- with the limits (torque_limit = the URDF's (10, 5) N m, phi_hat_limit = 2 N m):
  |phi_hat| <= (0.64, 2.0), |tau| <= (9.7, 5.0), 9743 of 10000 steps flagged as
  saturated; released at 10 s, the error is below 0.004 rad at 13 s;
- without them (both 1e12): phi_hat winds up linearly, (504, 335) N m at 5 s and
  (1087, 660) N m at 10 s, the torque reaches 1243 N m; released, the arm whips
  around (30 rad of error) and is still 0.96 rad off at 13 s.

Conditional integration alone (torque_limit only) bounds the estimate while stalled,
not after the release; projection alone (phi_hat_limit only) bounds it always.
"""

import math
import xml.etree.ElementTree as ET

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from support import ROOT
from twolink_ros.core.builders import controller_from_params
from twolink_ros.core.controllers import AbsmcGains, Controller, URDF_EFFORT_LIMITS
from twolink_ros.core.errors import ConfigError, InputError
from twolink_ros.core.model import Friction, TwoLinkModel
from twolink_ros.core.params import CONTROLLER, with_defaults
from twolink_ros.core.plant import PlantConfig, PlantSimulator
from twolink_ros.core.references import QuinticReference, ReferenceSample
from twolink_ros.core.safety import (check_magnitude, check_reference_jump,
                                     MAX_INPUT_MAGNITUDE, SAFE_MODES, safe_torque, SafetyConfig)
from twolink_ros.core.validate import bounds_of

RATE = 1000.0
DT = 1.0 / RATE
MAX_DAMPING = bounds_of(SafetyConfig, 'safe_damping').maximum
LOCKED = 10.0             # [s] joint 2 is locked, then released
DURATION = 15.0           # [s]
GOAL = (0.5, 1.0)         # [rad]
NO_LIMIT = 1e12
LIMIT = np.asarray(URDF_EFFORT_LIMITS)
PHI_LIMIT = AbsmcGains().phi_hat_limit


def run_stalled(phi_hat_limit, torque_limit):
    """
    Run the closed loop with joint 2 locked for LOCKED s, then free.

    Returns phi_hat, tau, saturated and e1 per step, each (N, 2).
    """
    sim = PlantSimulator(PlantConfig(friction=Friction((0.02, 0.02), (0.01, 0.01)),
                                     rate=RATE, substeps=2))
    law = Controller(AbsmcGains(phi_hat_limit=phi_hat_limit), torque_limit=torque_limit)
    ref = QuinticReference(start=(0.0, 0.0), goal=GOAL, t0=0.0, duration=1.0)
    n = int(DURATION * RATE)
    out = {k: np.zeros((n, 2)) for k in ('phi_hat', 'tau', 'e1')}
    out['saturated'] = np.zeros((n, 2), dtype=bool)
    for k in range(n):
        t = k * DT
        step = law.update(t, sim.q, sim.v, ref.sample(t))
        for key in out:
            out[key][k] = getattr(step, key)
        sim.step(t, DT, step.tau)
        if t < LOCKED:
            sim.x[1] = sim.x[3] = 0.0  # joint 2 against its stop
    return out


@pytest.fixture(scope='module')
def limited():
    """Stalled run with the default limits."""
    return run_stalled(PHI_LIMIT, URDF_EFFORT_LIMITS)


@pytest.fixture(scope='module')
def unlimited():
    """Stalled run without torque limit or projection."""
    return run_stalled(NO_LIMIT, (NO_LIMIT, NO_LIMIT))


LOCKED_STEPS = slice(0, int(LOCKED * RATE))
RELEASED_AT = int(LOCKED * RATE)


def test_stall_keeps_phi_hat_and_torque_bounded(limited):
    """Locked joint: |phi_hat| <= phi_hat_limit, |tau| <= torque_limit, all finite."""
    for key in ('phi_hat', 'tau', 'e1'):
        assert np.all(np.isfinite(limited[key])), key
    assert np.all(np.abs(limited['phi_hat']) <= PHI_LIMIT)
    assert np.all(np.abs(limited['tau']) <= LIMIT)
    # joint 2's estimate is pinned at the bound; it would go on growing (see below)
    assert np.abs(limited['phi_hat'][RELEASED_AT - 1, 1]) == pytest.approx(PHI_LIMIT)


def test_stall_is_flagged_as_saturation(limited):
    """Saturated steps are flagged, and a flagged joint's torque sits at its limit."""
    flagged = limited['saturated'][LOCKED_STEPS]
    assert flagged.any(axis=1).sum() > 0.9 * flagged.shape[0]
    tau = limited['tau'][LOCKED_STEPS]
    assert np.all(np.abs(tau[flagged]) == np.broadcast_to(LIMIT, tau.shape)[flagged])
    # released, the arm stops saturating once it has reached the goal
    assert not limited['saturated'][-int(RATE):].any()


def test_without_limits_phi_hat_winds_up(limited, unlimited):
    """The contrast: no torque limit, no projection -> phi_hat and tau grow without bound."""
    phi = np.abs(unlimited['phi_hat'])
    half, end = int(LOCKED * RATE / 2), RELEASED_AT - 1
    assert phi[end].max() > 100 * PHI_LIMIT
    assert np.all(phi[end] > 1.8 * phi[half])           # still growing, about linearly
    assert np.abs(unlimited['tau'][LOCKED_STEPS]).max() > 50 * LIMIT.max()
    assert not unlimited['saturated'].any()
    # and the wound-up estimate makes the release violent; with the limits it is not
    after = slice(RELEASED_AT, None)
    assert np.abs(unlimited['e1'][after]).max() > 10.0
    assert np.abs(limited['e1'][after]).max() <= max(GOAL) + 0.2
    at_13s = int(13.0 * RATE)
    assert np.abs(limited['e1'][at_13s]).max() < 0.01
    assert np.abs(unlimited['e1'][at_13s]).max() > 0.5


def test_conditional_integration_freezes_phi_hat_while_saturated():
    """
    Torque limit only (no projection): phi_hat does not move over a saturated period.

    That bounds it while stalled (|phi_hat| <= (0.42, 2.45) N m measured), but not after
    the release: unsaturated steps with a large s drive it to 14.7 N m within 70 ms,
    which the projection prevents.
    """
    out = run_stalled(NO_LIMIT, URDF_EFFORT_LIMITS)
    sat = out['saturated'][:-1].any(axis=1)
    assert sat.sum() > 1000
    np.testing.assert_array_equal(out['phi_hat'][1:][sat], out['phi_hat'][:-1][sat])
    assert np.abs(out['phi_hat'][LOCKED_STEPS]).max() < 1.5 * PHI_LIMIT
    assert np.abs(out['phi_hat'][RELEASED_AT:]).max() > 5 * PHI_LIMIT


def test_projection_alone_bounds_phi_hat():
    """Projection only (no torque limit): |phi_hat| <= phi_hat_limit, pinned while stalled."""
    out = run_stalled(PHI_LIMIT, (NO_LIMIT, NO_LIMIT))
    assert np.all(np.abs(out['phi_hat']) <= PHI_LIMIT)
    assert np.abs(out['phi_hat'][RELEASED_AT - 1]) == pytest.approx([PHI_LIMIT] * 2)


# --- the torque_limit default is the URDF's -------------------------------------------------

def test_torque_limit_default_is_the_urdf_effort_limits():
    """URDF_EFFORT_LIMITS, the paper arm's unset torque_limit, equal urdf/twolink.urdf."""
    robot = ET.parse(ROOT / 'urdf' / 'twolink.urdf').getroot()
    efforts = {j.get('name'): float(j.find('limit').get('effort'))
               for j in robot.iter('joint') if j.get('type') == 'revolute'}
    assert list(efforts) == ['joint1', 'joint2']
    assert tuple(efforts.values()) == URDF_EFFORT_LIMITS
    assert {spec.name: spec.default for spec in CONTROLLER}['torque_limit'] is None  # unset
    paper = controller_from_params(with_defaults(CONTROLLER, {}, 'controller'))
    assert paper.torque_limit == URDF_EFFORT_LIMITS


# --- core/safety.py --------------------------------------------------------------------

MODEL = TwoLinkModel()
Q = np.array([0.7, -0.4])
V = np.array([0.3, -1.2])


def config(mode, **kw):
    """Return a SafetyConfig with ``safe_mode`` ``mode``."""
    return SafetyConfig(safe_mode=mode, **kw)


@pytest.mark.parametrize('gravity_compensation', [True, False])
def test_safe_torque_of_each_mode(gravity_compensation):
    """zero: 0; gravity: g(q) (or 0 if the driver compensates); damping: that - d dq."""
    g = MODEL.gravity(Q) if gravity_compensation else np.zeros(2)
    expected = {'zero': np.zeros(2), 'gravity': g, 'damping': g - 0.5 * V}
    for mode, tau in expected.items():
        got = safe_torque(config(mode, safe_damping=0.5), MODEL, Q, V, LIMIT,
                          gravity_compensation)
        np.testing.assert_allclose(got, tau, rtol=0, atol=1e-15, err_msg=mode)


@pytest.mark.parametrize('mode', ['zero', 'gravity', 'damping'])
def test_safe_torque_without_a_state_is_zero(mode):
    """No trusted last state: zero torque in every mode."""
    for q, v in ((None, None), (Q, None), (None, V)):
        np.testing.assert_array_equal(safe_torque(config(mode), MODEL, q, v, LIMIT), 0.0)


def test_safe_torque_is_clipped_to_the_limit():
    """A huge damping torque is clipped to torque_limit."""
    tau = safe_torque(config('damping', safe_damping=MAX_DAMPING), MODEL,
                      Q, V, LIMIT)
    np.testing.assert_array_equal(tau, [-LIMIT[0], LIMIT[1]])


state = st.one_of(st.none(), st.lists(st.floats(allow_nan=True, allow_infinity=True),
                                      min_size=2, max_size=2).map(np.array))


@settings(derandomize=True, deadline=None, max_examples=300)
@given(mode=st.sampled_from(['zero', 'gravity', 'damping']), q=state, v=state,
       damping=st.floats(0.0, MAX_DAMPING),
       gravity_compensation=st.booleans(),
       limit=st.lists(st.floats(1e-3, 1e3), min_size=2, max_size=2).map(np.array))
def test_safe_torque_is_finite_and_within_limits(mode, q, v, damping, gravity_compensation,
                                                 limit):
    """Whatever the state (NaN, inf, huge or none): finite, (2,), within the limit."""
    tau = safe_torque(config(mode, safe_damping=damping), MODEL, q, v, limit,
                      gravity_compensation)
    assert tau.shape == (2,) and np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= limit)


def test_safe_modes_listed():
    """The documented modes are the accepted ones (others: see the ConfigError test)."""
    assert set(SAFE_MODES) == {'zero', 'gravity', 'damping'}


def test_reference_jump_check():
    """No previous reference: anything; up to the bound: fine; beyond, NaN, inf: refused."""
    check_reference_jump(None, np.array([5.0, -5.0]), 0.2)
    prev = np.array([0.1, -0.2])
    check_reference_jump(prev, prev + [0.19, -0.19], 0.2)
    for q_d in (prev + [0.0, 0.21], prev - [0.5, 0.0], np.array([math.nan, -0.2]),
                np.array([0.1, math.inf])):
        with pytest.raises(InputError, match='max_reference_jump'):
            check_reference_jump(prev, q_d, 0.2)


def test_magnitude_check():
    """Values up to MAX_INPUT_MAGNITUDE pass; beyond it, NaN and inf are refused."""
    check_magnitude('x', np.array([MAX_INPUT_MAGNITUDE, -MAX_INPUT_MAGNITUDE]))
    for bad in (1.0001 * MAX_INPUT_MAGNITUDE, 1.7e308, math.nan, -math.inf):
        with pytest.raises(InputError, match='x'):
            check_magnitude('x', np.array([0.0, bad]))


big = st.floats(-MAX_INPUT_MAGNITUDE, MAX_INPUT_MAGNITUDE)
pair = st.lists(big, min_size=2, max_size=2).map(np.array)


@settings(derandomize=True, deadline=None, max_examples=300)
@given(q=pair, v=pair, q_d=pair, v_d=pair, a_d=pair)
def test_inputs_within_the_magnitude_bound_keep_absmc_finite(q, v, q_d, v_d, a_d):
    """The bound is why: any input within it gives finite tau, s, phi_hat, then and after."""
    law = Controller(AbsmcGains())
    ref = ReferenceSample(q_d, v_d, a_d)
    for t in (0.0, 1e-3, 2e-3):
        out = law.update(t, q, v, ref)
        for x in (out.tau, out.s, out.phi_hat):
            assert np.all(np.isfinite(x))


def test_beyond_the_bound_absmc_can_be_poisoned():
    """Why the node checks magnitudes: one finite 1.7e308 state makes phi_hat NaN for good."""
    law = Controller(AbsmcGains())
    zero = np.zeros(2)
    ref = ReferenceSample(zero, zero, zero)
    law.update(0.0, zero, zero, ref)
    with np.errstate(all='ignore'):
        law.update(1e-3, np.full(2, 1.7e308), np.full(2, -1.7e308), ref)
        later = law.update(2e-3, zero, zero, ref)
    assert np.all(np.isnan(later.phi_hat)) and np.all(np.isnan(later.tau))


@pytest.mark.parametrize('field, value', [('state_timeout', 0.0), ('reference_timeout', -1.0),
                                          ('max_reference_jump', 0.0),
                                          ('max_future_stamp', math.nan),
                                          ('safe_damping', -0.1), ('safe_mode', 'brake')])
def test_safety_config_refuses_bad_values_by_name(field, value):
    """Non-positive timeouts and bounds, negative damping, unknown modes: ConfigError."""
    with pytest.raises(ConfigError, match=field):
        SafetyConfig(**{field: value})
