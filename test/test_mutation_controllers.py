"""
core/controllers.py at its boundaries and in its words.

What the mutation re-run of controllers.py (issue 25) found no test pinned
(docs/MUTATION.md lists the mutants each test kills).
"""

from dataclasses import dataclass, fields, FrozenInstanceError

import numpy as np
import pytest
from twolink_ros.core.controllers import (AbsmcGains, Controller, ControllerConfig, gain, Law,
                                          LAWS, make_controller, pd_gravity_law)
from twolink_ros.core.errors import ConfigError
from twolink_ros.core.model import Friction, UrdfArm
from twolink_ros.core.references import ReferenceSample

NO_LIMIT = (1e9, 1e9)
URDF = 'urdf/ur5.urdf'  # never loaded here: the config checks only the joints it names


@pytest.mark.parametrize('law', sorted(LAWS))
def test_every_laws_gains_are_frozen(law):
    """A gain set after construction would skip its bounds (k2 = 0: a torque of inf)."""
    gains = LAWS[law].gains()
    name = LAWS[law].params[0][0]
    with pytest.raises(FrozenInstanceError):
        setattr(gains, name, getattr(gains, name))


def test_absmc_gains_with_m_only_semi_definite_are_refused_in_one_line():
    """With h (k1 + lam) = 1/4 exactly, M of eq. (56) has the eigenvalue 0.0, not > 0."""
    with pytest.raises(ConfigError) as err:
        AbsmcGains(lam=(0.5, 5.0), k1=(0.5, 50.0), h=(0.25, 3.0))
    assert str(err.value) == (
        'absmc gains: M of eq. (56) must be positive definite (lam=(0.5, 5.0), '
        'k1=(0.5, 50.0), h=(0.25, 3.0)); smallest eigenvalue 0')


def _per_joint(law):
    """Return {name: default} of the gains of ``law`` given one value per joint (a tuple)."""
    return {f.name: f.default for f in fields(law.gains) if isinstance(f.default, tuple)}


@pytest.mark.parametrize('law', sorted(LAWS))
def test_every_gain_error_names_its_law_gain_and_joint(law):
    """A gain of zero, or of the wrong length, is one line naming law.gain (and the joint)."""
    gains = LAWS[law].gains
    per_joint = _per_joint(LAWS[law])
    for name, _ in LAWS[law].params:
        bad, where = ((10.0, 0.0), f'{name}[1]') if name in per_joint else (0.0, name)
        with pytest.raises(ConfigError) as err:
            gains(**{name: bad})
        assert str(err.value) == f'{law}.{where}: must be > 0, got 0.0'
    for name in per_joint:
        # The gains of two values at their defaults (absmc.k2's one value is every joint's).
        like = ', '.join(other for other in per_joint
                         if other != name and len(per_joint[other]) == 2)
        with pytest.raises(ConfigError) as err:
            gains(**{name: (1.0, 2.0, 3.0)})
        assert str(err.value) == f'{law}.{name}: expected 2 values like {like}, got 3'


def test_stsmc_on_the_reference_is_the_model_torque_and_integrates_nothing():
    """On it s = 0 exactly (sgn 0): tau = B ddq_d + C dq + g, as computed torque's; dz/dt 0."""
    q, v = np.array([0.3, -0.7]), np.array([0.4, 0.2])
    ref = ReferenceSample(q, v, np.array([1.5, -2.0]))
    stsmc, computed = (make_controller(ControllerConfig(kind=kind, torque_limit=NO_LIMIT))
                       for kind in ('stsmc', 'computed_torque'))
    out = stsmc.update(0.0, q, v, ref)
    assert out.tau.tolist() == computed.update(0.0, q, v, ref).tau.tolist()
    assert out.s.tolist() == [0.0, 0.0] and stsmc.rate == (0.0, 0.0)


def test_a_law_with_a_gain_without_a_description_is_refused_in_one_line():
    """Every gain needs its description (the parameter schema and docs read it)."""
    @dataclass(frozen=True)
    class Gains:
        kp: tuple = gain((1.0, 1.0), 'proportional gain')
        kd: tuple = (1.0, 1.0)

    with pytest.raises(ValueError) as err:
        Law('pd_bare', 'a PD without its words', Gains, pd_gravity_law, lambda g: g)
    assert str(err.value) == ("pd_bare: gains ['kd'] need a description: declare them with "
                              'gain(default, description)')


def test_gains_of_no_law_are_one_line_listing_the_laws():
    """Controller(gains) of a type no law has names the type and every law."""
    with pytest.raises(ConfigError) as err:
        Controller(Friction())
    assert str(err.value) == f'gains: Friction are the gains of no law of {sorted(LAWS)}'


def test_a_urdf_arms_torque_limit_is_one_per_joint_it_names():
    """Two limits for two joints named are taken; for three named, one line."""
    config = ControllerConfig(urdf_arm=UrdfArm(URDF, ('a', 'b')), torque_limit=(3.0, 2.0))
    assert config.torque_limit == (3.0, 2.0)
    with pytest.raises(ConfigError) as err:
        ControllerConfig(urdf_arm=UrdfArm(URDF, ('a', 'b', 'c')))
    assert str(err.value) == 'torque_limit: expected 3 values (one per joint), got 2'


def test_a_urdf_arm_without_joints_named_is_checked_when_its_model_is_built():
    """
    With joints None (the URDF's own) the config cannot count them; the controller can.

    Before, the config took len(None): a TypeError instead of one line.
    """
    config = ControllerConfig(urdf_arm=UrdfArm(URDF, None))
    assert config.urdf_arm.joints is None
    with pytest.raises(ConfigError) as err:
        make_controller(config)
    assert str(err.value) == 'absmc.lam: expected 6 values (one per joint of the model), got 2'
