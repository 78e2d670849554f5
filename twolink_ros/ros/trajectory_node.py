"""
Trajectory generator node: the reference q_d, dq_d, ddq_d as a JointTrajectory.

Publishes one stamped point per control instant (positions, velocities,
accelerations), from the core reference selected by ``type`` (the paper's 0.5 sin t by
default).
"""

import array

from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from twolink_ros.core.params import reference_from_params, TRAJECTORY
from twolink_ros.ros import topics
from twolink_ros.ros.clocked import ClockedSource, NS
from twolink_ros.ros.node_main import run


class TrajectoryNode(ClockedSource):
    """Thin shell over a core reference object."""

    def __init__(self):
        super().__init__('trajectory', TRAJECTORY)
        self.reference = reference_from_params(self.params)
        self.pub = self.create_publisher(JointTrajectory, topics.REFERENCE, self.qos)
        # Built once, refilled per sample (conversions.reference builds a new one: about
        # ten times the cost of refilling).
        self._point = JointTrajectoryPoint()
        self._msg = JointTrajectory(joint_names=list(self.joints), points=[self._point])

    def publish_at(self, stamp_ns: int) -> None:
        """Publish the reference at ``stamp_ns``."""
        sample = self.reference.sample(stamp_ns * 1e-9)
        msg, point = self._msg, self._point
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, NS)
        point.positions = array.array('d', sample.q.tolist())
        point.velocities = array.array('d', sample.v.tolist())
        point.accelerations = array.array('d', sample.a.tolist())
        self.pub.publish(msg)


def main(args=None):
    """Entry point of ``ros2 run twolink_ros trajectory``."""
    return run(TrajectoryNode, args)
