"""
core/builders.py: the URDF torque limits, the safety builder's words, each node's check.

What a mutation run found no test pinned (docs/MUTATION.md lists the mutants each test
kills): the file tests reach ``safety_from_params`` only after the schema has checked
every safety value, but a live parameter change (controller_node) calls it directly.
"""

import pytest
from twolink_ros.core.builders import safety_from_params, urdf_torque_limit, validate_node
from twolink_ros.core.errors import ConfigError
from twolink_ros.core.model import UrdfArm
from twolink_ros.core.params import CONTROLLER, with_defaults
from urdf_support import joint, link, robot

CONTROLLER_DEFAULTS = with_defaults(CONTROLLER, {}, 'controller')


def _arm(tmp_path, first_joint_inner: str, kind: str = 'revolute') -> UrdfArm:
    """Return a two-joint arm whose first joint has ``first_joint_inner`` (axis, limit)."""
    path = tmp_path / 'arm.urdf'
    path.write_text(robot(link('base', inertial=False), link('l1'), link('l2'),
                          joint('j1', 'base', 'l1', kind, inner=first_joint_inner),
                          joint('j2', 'l1', 'l2')))
    return UrdfArm(str(path), None, 'l2')


def _limit(effort: str) -> str:
    return f'<axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="{effort}" velocity="10"/>'


def test_a_urdf_effort_limit_below_one_newton_metre_is_the_torque_limit(tmp_path):
    assert urdf_torque_limit(_arm(tmp_path, _limit('0.5'))) == (0.5, 10.0)


@pytest.mark.parametrize('inner, kind', [(_limit('0'), 'revolute'),
                                         ('<axis xyz="0 0 1"/>', 'continuous')],
                         ids=['zero', 'unlimited'])
def test_a_joint_without_an_effort_limit_asks_for_torque_limit(tmp_path, inner, kind):
    arm = _arm(tmp_path, inner, kind)
    with pytest.raises(ConfigError) as err:
        urdf_torque_limit(arm)
    assert str(err.value) == (f"controller.torque_limit: unset, and joint 'j1' of {arm.urdf} "
                              'has no effort limit (<limit effort=...>); set torque_limit, '
                              'one value per joint [N m]')


@pytest.mark.parametrize('name, value, message', [
    ('safety.state_timeout', -1.0,
     'controller.safety.state_timeout: must be > 0, <= 1, got -1.0'),
    ('safety.reacquire_samples', 1,
     'controller.safety.reacquire_samples: must be >= 2, <= 100, got 1'),
    ('command_format', 'json', 'controller.command_format: must be one of '
                               "['float64_multi_array', 'joint_state'], got 'json'"),
])
def test_a_live_safety_value_is_refused_in_one_line_naming_it(name, value, message):
    """The reason a `ros2 param set` on the running controller gets back."""
    with pytest.raises(ConfigError) as err:
        safety_from_params({**CONTROLLER_DEFAULTS, name: value})
    assert str(err.value) == message


@pytest.mark.parametrize('section, values, message', [
    ('trajectory', {'sine.amplitude': [1.0, 2.0, 3.0]},
     'trajectory.sine.amplitude: expected 2 values (one per joint of joints, unset: joint1, '
     'joint2), got 3'),
    ('disturbance', {'torque.pulse.amplitude': [1.0, 2.0, 3.0]},
     'disturbance.torque.pulse.amplitude: expected 2 values, got 3'),
])
def test_each_node_is_checked_by_its_builder(section, values, message):
    """The trajectory and disturbance nodes' start-up check (and `twolink run`'s)."""
    with pytest.raises(ConfigError) as err:
        validate_node(section, values)
    assert str(err.value) == message


def test_a_model_urdf_error_of_a_controller_that_names_its_joints_names_the_controller():
    """Joints given: the URDF is first loaded by the ControllerConfig's builder, not joints."""
    with pytest.raises(ConfigError) as err:
        validate_node('controller', {'joints': ['j1', 'j2'], 'model.urdf': '/nonexistent.urdf'})
    assert str(err.value) == "controller.model.urdf: no such file '/nonexistent.urdf'"
