"""
The private rclpy APIs of twolink_ros.ros.compat still exist and work in this rclpy.

And no other module of the package touches them, so a change of rclpy is fixed in one
file. Real rclpy nodes in a private context, no mocks.
"""

import ast
from pathlib import Path
import time

import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String

from twolink_ros.ros import compat

ROOT = Path(__file__).resolve().parents[1]
PRIVATE = ('_time_source', 'take_message', '_parameter_overrides')
TIMEOUT = 10.0


def test_private_names_only_in_compat():
    for path in (ROOT / 'twolink_ros').rglob('*.py'):
        if path.name == 'compat.py':
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            name = node.attr if isinstance(node, ast.Attribute) else \
                node.value if isinstance(node, ast.Constant) else None
            assert name not in PRIVATE, f'{path.relative_to(ROOT)}:{node.lineno} uses {name}'


def test_time_source(rclpy_context):
    node = Node('compat_time', context=rclpy_context,
                parameter_overrides=[Parameter('use_sim_time', value=True)])
    try:
        source = compat.time_source(node)
        assert source is not None and source.ros_time_is_active
        for name in ('clock_callback', 'detach_node', 'ros_time_is_active'):
            assert hasattr(source, name), name
    finally:
        node.destroy_node()


def test_parameter_overrides(rclpy_context):
    node = Node('compat_params', context=rclpy_context,
                parameter_overrides=[Parameter('gain', value=10)])
    try:
        overrides = compat.parameter_overrides(node)
        assert overrides['gain'].value == 10
        overrides['gain'] = Parameter('gain', value=10.0)  # modified in place, as used
        assert node.declare_parameter('gain', 1.0).value == 10.0
    finally:
        node.destroy_node()


@pytest.mark.parametrize('text', ['hello'])
def test_take_serialized(rclpy_context, text):
    node = Node('compat_take', context=rclpy_context)
    try:
        sub = node.create_subscription(String, 'compat_take', lambda msg: None, 10, raw=True)
        pub = node.create_publisher(String, 'compat_take', 10)
        assert compat.take_serialized(sub) is None
        deadline = time.monotonic() + TIMEOUT
        data = None
        while data is None and time.monotonic() < deadline:
            pub.publish(String(data=text))
            time.sleep(0.05)
            data = compat.take_serialized(sub)
        assert isinstance(data, bytes) and text.encode() in data
    finally:
        node.destroy_node()
