"""
core/topics.py: each topic's message type is a ROS 2 message, the standard ones ROS's.

What a mutation run found no test pinned (docs/MUTATION.md lists the mutants each test
kills): the names are pinned by the parameter reference (the recorder's topics), the
types only by the graph tests, which the pure tests here do not start; the controller
state's field names by test_windows.py's bag test (a bag read back).
"""

import importlib

import pytest
from twolink_ros.core import topics
from twolink_ros.ros.launch_plan import RECORDER


@pytest.mark.parametrize('name', sorted(topics.TOPICS))
def test_each_topics_type_is_a_ros_message(name):
    package, kind, message = topics.TOPICS[name].msgtype.split('/')
    cls = getattr(importlib.import_module(f'{package}.{kind}'), message)
    assert kind == 'msg' and hasattr(cls, 'get_fields_and_field_types')
    assert topics.TYPES[name] == topics.TOPICS[name].msgtype


def test_the_standard_topics_have_the_types_other_ros_tools_expect():
    """robot_state_publisher, rviz, ros2 bag and rqt read these names with these types."""
    assert {name: topics.TYPES[name] for name in (topics.CLOCK, topics.JOINT_STATES,
                                                  topics.DIAGNOSTICS,
                                                  topics.ROBOT_DESCRIPTION)} == {
        '/clock': 'rosgraph_msgs/msg/Clock', 'joint_states': 'sensor_msgs/msg/JointState',
        '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
        'robot_description': 'std_msgs/msg/String'}
    assert topics.TYPES[topics.REFERENCE] == 'trajectory_msgs/msg/JointTrajectory'


def test_parameter_events_are_ross_topic_of_ros_parameter_events():
    """The recorder writes each node's parameters into the bag as ROS itself publishes them."""
    assert (topics.PARAMETER_EVENTS, topics.PARAMETER_EVENT_TYPE) == (
        '/parameter_events', 'rcl_interfaces/msg/ParameterEvent')
    assert hasattr(importlib.import_module('rcl_interfaces.msg'), 'ParameterEvent')


def test_the_recorders_status_is_its_full_node_name_at_the_root():
    """As every node's status is named (README); `twolink run` follows it by this name."""
    assert topics.RECORDER_STATUS == f'/{RECORDER}'
