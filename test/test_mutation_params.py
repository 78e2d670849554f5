"""
core/params.py's code (lines 385 on) where a mutation run found no test pinning it.

docs/MUTATION.md lists the mutants each test kills; the schema tables above are pinned
by the generated docs/PARAMETERS.md (test_docs).
"""

import pytest
from support import ROOT
from twolink_ros.core.builders import (controller_from_params, disturbance_from_params,
                                       gains_from_params, joints_from_params,
                                       plant_from_params, reference_from_params)
from twolink_ros.core.controllers import AbsmcGains
from twolink_ros.core.errors import ConfigError
from twolink_ros.core.params import (check, CONTROLLER, did_you_mean, DISTURBANCE, KINDS,
                                     ParamSpec, PLANT, TRAJECTORY, with_defaults)
from twolink_ros.ros.parameters import descriptor

KNOWN = {spec.name for spec in CONTROLLER}


@pytest.mark.parametrize('name, hint', [
    ('absmc.adaptive_switching_gain_k2', 'absmc.k2'),
    ('safety.watchdog_of_the_joint_states_topic_state_timeout', 'safety.state_timeout'),
])
def test_a_name_ending_in_a_known_one_is_hinted_by_its_words(name, hint):
    """Names too far apart for a spelling match: the known name its last words are."""
    assert did_you_mean(name, KNOWN, words=True) == f' (did you mean {hint}?)'


@pytest.mark.parametrize('values, message', [
    ({'rat': 5.0}, 'controller.rat: unknown parameter (did you mean rate?)'),
    ({'zzz_unknown': 1, 'aaa_unknown': 2}, 'controller.aaa_unknown: unknown parameter'),
    ({'absmc.adaptive_switching_gain_k2': 1.0},  # hinted by its words
     'controller.absmc.adaptive_switching_gain_k2: unknown parameter (did you mean absmc.k2?)'),
])
def test_an_unknown_parameter_is_refused_naming_the_first(values, message):
    with pytest.raises(ConfigError) as err:
        with_defaults(CONTROLLER, values, 'controller')
    assert str(err.value) == message


def test_rclpy_builtins_are_not_unknown():
    merged = with_defaults(CONTROLLER, {'use_sim_time': True}, 'controller')
    assert set(merged) == KNOWN


SPECS = {spec.name: spec for spec in CONTROLLER}


@pytest.mark.parametrize('value, message', [
    (5, 'controller.mode: expected a string, got 5'),
    (True, 'controller.mode: expected a string, got True (YAML on/off/yes/no/y/n are bools: '
           'quote the word)'),
])
def test_a_string_parameter_given_another_type_is_one_line(value, message):
    with pytest.raises(ConfigError) as err:
        check(SPECS['mode'], value, 'controller')
    assert str(err.value) == message


def test_a_one_for_all_parameter_keeps_a_value_per_joint():
    """k2: one number (or a list of one) for every joint, or one per joint kept as given."""
    assert check(SPECS['absmc.k2'], [10.0, 20.0], 'controller') == [10.0, 20.0]
    assert check(SPECS['absmc.k2'], 5, 'controller') == [5.0]


@pytest.mark.parametrize('name, value, message', [
    ('joints', 'joint1', "controller.joints: expected a list, got 'joint1'"),
    ('joints', ['a', 1], "controller.joints: expected a list of strings, got ['a', 1]"),
    ('absmc.k2', [1.0, 'x'], "controller.absmc.k2[1]: expected a number, got 'x'"),
    ('safety.reacquire_samples', 5.0, 'controller.safety.reacquire_samples: expected an '
                                      'integer (ROS type INTEGER: no decimal point), got 5.0'),
])
def test_a_value_of_the_wrong_type_is_one_line_naming_the_parameter(name, value, message):
    with pytest.raises(ConfigError) as err:
        check(SPECS[name], value, 'controller')
    assert str(err.value) == message


def test_a_value_out_of_range_is_one_line_and_the_bounds_are_inclusive_as_written():
    """safety.state_timeout is > 0, <= 1: 1 itself is taken."""
    spec = SPECS['safety.state_timeout']
    assert check(spec, 1.0, 'controller') == 1.0
    for value in (0.0, 2.0):
        with pytest.raises(ConfigError) as err:
            check(spec, value, 'controller')
        why = ' (beyond it a silent joint_states stream is caught too late: an arm moving at ' \
              '1 rad/s travels a radian on its last command)' if value > 1.0 else ''
        assert str(err.value) == \
            f'controller.safety.state_timeout: must be > 0, <= 1{why}, got {value}'


def test_the_controllers_model_has_its_mass_scale():
    nominal = controller_from_params(with_defaults(CONTROLLER, {}, 'controller')).model
    scaled = controller_from_params(
        with_defaults(CONTROLLER, {'model.mass_scale': 2.0}, 'controller')).model
    assert scaled == nominal.with_mass_scale(2.0) and scaled.m1 == 2.0 * nominal.m1


def test_a_bad_arm_parameter_is_named_with_its_node_and_prefix():
    """The check of ArmParameters, for a dict that did not pass the schema's (as a test's)."""
    p = with_defaults(PLANT, {}, 'plant')
    with pytest.raises(ConfigError) as err:
        plant_from_params({**p, 'arm.m1': 0.0})
    assert str(err.value) == 'plant.arm.m1: must be > 0, got 0.0'


def test_a_urdf_arm_has_the_mass_scale_of_its_node():
    """The controller's model takes model.mass_scale; the plant's arm is the URDF's (1)."""
    urdf = str(ROOT / 'urdf' / 'twolink.urdf')
    controller = controller_from_params(with_defaults(
        CONTROLLER, {'model.urdf': urdf, 'model.mass_scale': 2.0}, 'controller'))
    plant = plant_from_params(with_defaults(PLANT, {'arm.urdf': urdf}, 'plant'))
    assert controller.urdf_arm.mass_scale == 2.0 and plant.urdf_arm.mass_scale == 1.0


def test_joints_named_twice_are_one_line():
    with pytest.raises(ConfigError) as err:
        joints_from_params({'joints': ['a', 'a']}, None)
    assert str(err.value) == "joints: expected distinct non-empty names, got ['a', 'a']"


@pytest.mark.parametrize('values, message', [
    ({'arm.urdf': 'nope.urdf'}, "plant.arm.urdf: no such file 'nope.urdf'"),
    ({'joints': ['nope', 'x']}, "plant.joints: ['nope', 'x'] not in {urdf!r} (its joints: "
                                "['joint1', 'joint2'])"),
    ({'arm.tip_frame': 'base_link', 'joints': ['joint1']},
     "plant.arm.tip_frame: 'base_link' is not on the chain of joints: joint1 do not move it "
     '(the joints that do: none); give a link at or beyond joint1'),
])
def test_a_urdf_error_names_the_nodes_own_parameter(values, message):
    """The model's words (model.urdf, model.joints) become the plant's (arm.urdf, joints)."""
    urdf = str(ROOT / 'urdf' / 'twolink.urdf')
    with pytest.raises(ConfigError) as err:
        plant_from_params(with_defaults(PLANT, {'arm.urdf': urdf, **values}, 'plant'))
    assert str(err.value) == message.format(urdf=urdf)


def test_arm_data_for_three_joints_on_the_paper_arm_is_refused(tmp_path):
    """The paper arm's plant has two joints, whatever its arm data file lists."""
    data = tmp_path / 'arm.yaml'
    data.write_text('joints: [a, b, c]\narmature: [0.1, 0.2, 0.3]\n')
    with pytest.raises(ConfigError) as err:
        plant_from_params(with_defaults(
            PLANT, {'arm_data': str(data), 'joints': ['a', 'b', 'c']}, 'plant'))
    assert str(err.value) == 'joints: expected 2 names (an arm of 2 joints), got 3'


def test_armature_set_twice_is_refused_naming_both(tmp_path):
    data = tmp_path / 'arm.yaml'
    data.write_text('joints: [joint1, joint2]\narmature: [0.1, 0.2]\n')
    with pytest.raises(ConfigError) as err:
        plant_from_params(with_defaults(
            PLANT, {'arm_data': str(data), 'armature': [0.5]}, 'plant'))
    assert str(err.value) == (f'plant.armature: set here and by plant.arm_data '
                              f'({str(data)!r}); leave one')


def test_a_plant_mode_not_checked_by_the_schema_is_named():
    """plant_from_params' own check, for a dict that did not pass the schema's."""
    with pytest.raises(ConfigError) as err:
        plant_from_params({**with_defaults(PLANT, {}, 'plant'), 'mode': 'fast'})
    assert str(err.value) == "plant.mode: must be one of ['lockstep', 'realtime'], got 'fast'"


def test_a_plant_config_error_is_named_in_the_plant_section():
    with pytest.raises(ConfigError) as err:
        plant_from_params(with_defaults(PLANT, {'armature': [0.01]}, 'plant'))
    assert str(err.value) == ('plant.armature: needs engine: mujoco (the RK4 plant is the '
                              "controller's own model, without armature, Stribeck friction or "
                              'payload)')


def test_a_trajectory_type_not_checked_by_the_schema_is_named():
    with pytest.raises(ConfigError) as err:
        reference_from_params({**with_defaults(TRAJECTORY, {}, 'trajectory'), 'type': 'spline'})
    assert str(err.value) == ("trajectory.type: must be one of ['quintic', 'sine', "
                              "'waypoints'], got 'spline'")


@pytest.mark.parametrize('values, message', [
    ({'sine.amplitude': [0.1, 0.2, 0.3]},
     'expected 2 values (one per joint of joints, unset: joint1, joint2), got 3'),
    ({'joints': ['a', 'b', 'c'], 'sine.amplitude': [0.1, 0.2]},
     'expected 3 values (one per joint of joints), got 2'),
])
def test_a_trajectory_of_the_wrong_size_says_how_many_joints(values, message):
    with pytest.raises(ConfigError) as err:
        reference_from_params(with_defaults(TRAJECTORY, values, 'trajectory'))
    assert str(err.value) == 'trajectory.sine.amplitude: ' + message


def test_waypoint_positions_of_the_wrong_size_say_how_many():
    values = {'type': 'waypoints', 'waypoints.times': [0.0, 1.0],
              'waypoints.positions': [0.0, 0.0, 0.1]}
    with pytest.raises(ConfigError) as err:
        reference_from_params(with_defaults(TRAJECTORY, values, 'trajectory'))
    assert str(err.value) == ('trajectory.waypoints.positions: expected 4 values (2 per time), '
                              'got 3')


def test_waypoint_velocities_are_one_row_per_time():
    values = {'type': 'waypoints', 'waypoints.times': [0.0, 1.0],
              'waypoints.positions': [0.0, 0.0, 0.1, 0.2],
              'waypoints.velocities': [0.0, 0.0, 0.3, 0.4]}
    reference = reference_from_params(with_defaults(TRAJECTORY, values, 'trajectory'))
    assert reference.velocities.tolist() == [[0.0, 0.0], [0.3, 0.4]]


@pytest.mark.parametrize('changes, message', [
    ({'torque.pulse.width': -1.0}, 'disturbance.torque.pulse.width: must be > 0, got -1.0'),
    ({'torque.pulse.amplitude': [1.0, 2.0, 3.0]},
     'disturbance.torque.pulse.amplitude: expected 2 values, got 3'),
])
def test_a_disturbance_error_is_named_in_its_section(changes, message):
    """The profile's own checks (a dict that did not pass the schema's, as a test's)."""
    with pytest.raises(ConfigError) as err:
        disturbance_from_params({**with_defaults(DISTURBANCE, {}, 'disturbance'), **changes})
    assert str(err.value) == message


def test_default_gains_are_given_one_per_joint():
    """Three joints named, or the Panda's seven from its URDF: every default gain per joint."""
    three = controller_from_params(with_defaults(
        CONTROLLER, {'joints': ['a', 'b', 'c'], 'torque_limit': [1.0] * 3}, 'controller'))
    assert three.law_gains['absmc'] == AbsmcGains(
        lam=(5.0,) * 3, k1=(50.0,) * 3, h=(3.0,) * 3, k2=(10.0,) * 3, phi_hat_limit=2.0)
    panda = controller_from_params(with_defaults(
        CONTROLLER, {'model.urdf': str(ROOT / 'urdf' / 'panda.urdf')}, 'controller'))
    assert len(panda.law_gains['absmc'].lam) == 7


def test_gains_of_an_unknown_law_are_one_line():
    with pytest.raises(ConfigError) as err:
        gains_from_params(with_defaults(CONTROLLER, {}, 'controller'), 'nope')
    assert str(err.value) == "controller.type: unknown controller 'nope'"


@pytest.mark.parametrize('changes, message', [
    ({'type': 'magic'}, "controller.type: must be one of ['absmc', 'computed_torque', "
                        "'pd_gravity', 'smc', 'stsmc'], got 'magic'"),
    ({'model.m1': 0.0}, 'controller.model.m1: must be > 0, got 0.0'),
    ({'model.urdf': 'nope.urdf'}, "controller.model.urdf: no such file 'nope.urdf'"),
])
def test_a_controller_error_is_named_in_its_section(changes, message):
    """controller_from_params' own checks (a dict that did not pass the schema's)."""
    with pytest.raises(ConfigError) as err:
        controller_from_params({**with_defaults(CONTROLLER, {}, 'controller'), **changes})
    assert str(err.value) == message


def test_the_torque_limit_given_is_the_controllers():
    config = controller_from_params(
        with_defaults(CONTROLLER, {'torque_limit': [3.0, 1.5]}, 'controller'))
    assert tuple(config.torque_limit) == (3.0, 1.5)


# main's ParamSpec (the bounds of a spec from its source field); its survivors.
@pytest.mark.parametrize('default', [[1, 2], (1.0, 2.0), None])
def test_a_default_of_no_ros_type_is_refused_in_one_line(default):
    """A list of ints or a tuple would be declared as a double array the node refuses."""
    with pytest.raises(ValueError) as err:
        ParamSpec('x', default, 'd')
    assert str(err.value) == f'no parameter kind for the default {default!r}'


def test_a_kind_of_no_ros_type_is_refused_in_one_line():
    with pytest.raises(ValueError) as err:
        ParamSpec('x', 1.0, 'd', kind='float')
    assert str(err.value) == f"x: kind 'float' is not one of {KINDS}"


def test_each_spec_makes_the_ros_descriptor_of_its_range():
    """A spec of a bounded field has its range: the node declares it (ros2 param describe)."""
    for schema in (PLANT, TRAJECTORY, DISTURBANCE, CONTROLLER):
        for spec in schema:
            assert isinstance(spec.read_only, bool), spec.name
            assert descriptor(spec).read_only == spec.read_only, spec.name
    timeout = descriptor(SPECS['safety.state_timeout'])
    assert [(r.from_value, r.to_value) for r in timeout.floating_point_range] == [(0.0, 1.0)]
    assert timeout.additional_constraints == '> 0, <= 1'
