"""
core/model.py where a mutation run found no test pinning it.

docs/MUTATION.md lists the mutants each test kills.
"""

import pytest
from support import ROOT
from twolink_ros.core.errors import ConfigError
from twolink_ros.core.model import UrdfArm

TWOLINK = str(ROOT / 'urdf' / 'twolink.urdf')


def test_urdf_arm_joints_are_a_tuple_of_names():
    """A list of joints (as a YAML file gives them) is kept as a tuple: it loads."""
    arm = UrdfArm(TWOLINK, ['joint1', 'joint2'])
    assert arm.joints == ('joint1', 'joint2')
    assert arm.load().n == 2


@pytest.mark.parametrize('given, text', [
    ({'gravity': (0.0, 9.81)}, 'model.gravity: expected 3 values, got 2'),
    ({'mass_scale': 0.0}, 'model.mass_scale: must be > 0, got 0.0'),
    ({'mass_scale': 'x'}, "model.mass_scale: expected a number, got 'x'")])
def test_a_bad_urdf_arm_is_one_line_naming_the_model_parameter(given, text):
    with pytest.raises(ConfigError) as err:
        UrdfArm(TWOLINK, None, **given)
    assert str(err.value) == text
