"""
Topic names, message types and state fields of the graph, without rclpy.

The nodes (``twolink_ros.ros.topics``) and the bag tools (``twolink_ros.analysis``,
which must run without ROS) both read them from here. Names are relative to the
graph's namespace except /clock and /diagnostics, which are global by ROS convention.
"""

from pathlib import Path

CLOCK = '/clock'
DIAGNOSTICS = '/diagnostics'
JOINT_STATES = 'joint_states'
REFERENCE = 'reference'
DISTURBANCE_TORQUE = 'disturbance/torque'
DISTURBANCE_TIP = 'disturbance/tip_wrench'
# The controller publishes ~/commands and ~/state; these are their expanded names for
# the default node name, as the plant and a bag see them.
COMMANDS_PRIVATE = '~/commands'
CONTROLLER_STATE_PRIVATE = '~/state'
COMMANDS = 'controller/commands'
CONTROLLER_STATE = 'controller/state'
LUMPED_DISTURBANCE_PRIVATE = '~/lumped_disturbance'
LUMPED_DISTURBANCE = 'plant/lumped_disturbance'

JOINT_STATE_TYPE = 'sensor_msgs/msg/JointState'
TYPES = {
    JOINT_STATES: JOINT_STATE_TYPE,
    REFERENCE: 'trajectory_msgs/msg/JointTrajectory',
    DISTURBANCE_TORQUE: 'trajectory_msgs/msg/JointTrajectory',
    DISTURBANCE_TIP: 'geometry_msgs/msg/WrenchStamped',
    CONTROLLER_STATE: JOINT_STATE_TYPE,
    LUMPED_DISTURBANCE: JOINT_STATE_TYPE,
    COMMANDS: 'std_msgs/msg/Float64MultiArray',
    CLOCK: 'rosgraph_msgs/msg/Clock',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
}

# Quantities of the controller state message, one entry per joint each, named
# '<joint>/<quantity>'.
STATE_FIELDS = ('e1', 'e2', 's', 'phi_hat', 'tau')


def report_folder(bag) -> Path:
    """Return where the report of ``bag`` lives by default: ``<bag>-report`` beside it."""
    bag = Path(bag)
    return bag.with_name(bag.name + '-report')
