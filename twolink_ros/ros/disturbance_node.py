"""
Disturbance injector node: joint torque disturbance and optional tip wrench.

The joint disturbance tau_d (a load torque, eq. (1)) is a sensor_msgs/JointState with
``effort`` per named joint; the extra tip force is a geometry_msgs/WrenchStamped that
the plant maps through J^T(q). Both are stamped with the control instant.
"""

import array

from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState

from twolink_ros.core.params import DISTURBANCE, disturbance_from_params
from twolink_ros.ros import topics
from twolink_ros.ros.clocked import ClockedSource, NS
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
        # Built once, refilled per sample (cheaper than building new ones).
        self._torque_msg = JointState(name=list(self.joints))
        self._tip_msg = WrenchStamped()
        self._tip_msg.header.frame_id = 'base'

    def publish_at(self, stamp_ns: int) -> None:
        """Publish the disturbance at ``stamp_ns``."""
        tau_d, tip = self.disturbance.sample(stamp_ns * 1e-9)
        sec, nanosec = divmod(stamp_ns, NS)
        msg = self._torque_msg
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        msg.effort = array.array('d', tau_d.tolist())
        self.pub_torque.publish(msg)
        if self.pub_tip is not None:
            msg = self._tip_msg
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
            msg.wrench.force.x, msg.wrench.force.y = float(tip[0]), float(tip[1])
            self.pub_tip.publish(msg)


def main(args=None):
    """Entry point of ``ros2 run twolink_ros disturbance``."""
    return run(DisturbanceNode, args)
