"""
Test isolation: a test's in-process nodes leave the domain with its rclpy_context.

Whatever still holds a node after its test (a failing test's traceback keeps its
locals), the node is destroyed with the fixture's context, so a later test's `twolink
run` does not find another graph's publisher on the domain. The two tests run in order.
"""

from rclpy.node import Node
from sensor_msgs.msg import JointState
from twolink_ros.ros import topics
from twolink_ros.ros.watch import DomainWatch

_held = []  # as a traceback would hold them


def test_a_node_is_held_past_its_test(rclpy_context):
    node = Node('lingering_publisher', context=rclpy_context)
    node.create_publisher(JointState, topics.JOINT_STATES, topics.LOCKSTEP_QOS)
    _held.append(node)


def test_b_the_held_node_has_left_the_domain(rclpy_context):
    watch = DomainWatch(rclpy_context.get_domain_id())
    try:
        others = watch.others()
    finally:
        watch.close()
    assert not [o for o in others if 'lingering_publisher' in o], others
