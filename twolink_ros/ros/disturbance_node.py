"""
Disturbance injector node: joint torque disturbance and optional tip wrench.

The joint disturbance tau_d (a load torque, eq. (1)) is a sensor_msgs/JointState with
``effort`` per named joint; the extra tip force is a geometry_msgs/WrenchStamped that
the plant maps through J^T(q). Both are stamped with the control instant.
"""

from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState

from twolink_ros.core.params import DISTURBANCE, disturbance_from_params
from twolink_ros.ros import conversions as conv
from twolink_ros.ros import topics
from twolink_ros.ros.clocked import ClockedSource
from twolink_ros.ros.node_main import run


class DisturbanceNode(ClockedSource):
    """Thin shell over a core DisturbanceConfig."""

    def __init__(self):
        super().__init__('disturbance', DISTURBANCE)
        self.disturbance = disturbance_from_params(self.params)
        self.pub_torque = self.create_publisher(JointState, topics.DISTURBANCE_TORQUE,
                                                self.qos)
        self.pub_tip = (self.create_publisher(WrenchStamped, topics.DISTURBANCE_TIP, self.qos)
                        if self.params['publish_tip'] else None)

    def publish_at(self, stamp_ns: int) -> None:
        """Publish the disturbance at ``stamp_ns``."""
        tau_d, tip = self.disturbance.sample(stamp_ns * 1e-9)
        self.pub_torque.publish(conv.joint_state(stamp_ns, self.joints, effort=tau_d))
        if self.pub_tip is not None:
            msg = WrenchStamped()
            msg.header.stamp = conv.to_time(stamp_ns)
            msg.header.frame_id = 'base'
            msg.wrench.force.x, msg.wrench.force.y = float(tip[0]), float(tip[1])
            self.pub_tip.publish(msg)


def main(args=None):
    """Entry point of ``ros2 run twolink_ros disturbance``."""
    return run(DisturbanceNode, args)
