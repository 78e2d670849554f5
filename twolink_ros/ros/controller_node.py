"""ABSMC controller node (or a baseline, by ``type``), publishing effort commands.

Subscribes ``joint_states`` and ``reference``; publishes the torque on ``~/commands``
(std_msgs/Float64MultiArray in the order of ``joints``: the ros2_control
effort/forward command controller convention) and its internal signals on ``~/state``.

lockstep: computes once per stamp, when the joint state and the reference of that
stamp have both arrived. realtime: computes on every joint state with the latest
reference. Gains can be changed live (``ros2 param set``); gains that violate eq. (56),
are non-positive or non-finite are refused with the reason and the old gains stay.
"""

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from twolink_ros.core.controllers import make_controller
from twolink_ros.core.errors import ConfigError, InputError
from twolink_ros.core.params import (CONTROLLER, controller_from_params, gains_from_params,
                                     joints_from_params)
from twolink_ros.ros import conversions as conv
from twolink_ros.ros import topics
from twolink_ros.ros.node_main import run
from twolink_ros.ros.parameters import current, declare, plain


class ControllerNode(Node):
    """Thin shell over a core Controller: callbacks cache, ``_compute`` computes."""

    def __init__(self):
        super().__init__('controller')
        p = declare(self, CONTROLLER, 'controller')
        self.joints = joints_from_params(p)
        self.mode = p['mode']
        self.config = controller_from_params(p)
        self.controller = make_controller(self.config)
        qos = topics.control_qos(self.mode)
        self.pub_command = self.create_publisher(Float64MultiArray, topics.COMMANDS_PRIVATE,
                                                 qos)
        self.pub_state = self.create_publisher(JointState, topics.CONTROLLER_STATE_PRIVATE,
                                               topics.MONITOR_QOS)
        self.create_subscription(JointState, topics.JOINT_STATES, self.on_joint_state, qos)
        self.create_subscription(JointTrajectory, topics.REFERENCE, self.on_reference, qos)
        self.states = {}       # lockstep: stamp ns -> (q, v)
        self.references = {}   # lockstep: stamp ns -> ReferenceSample
        self.latest_reference = None
        self.last_stamp = None
        self.rejected = 0
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.get_logger().info(f'{self.config.kind} controller on {list(self.joints)}, '
                               f'{self.mode}; commands on {self.pub_command.topic_name}')

    # --- callbacks store ---------------------------------------------------------------
    def on_joint_state(self, msg: JointState):
        """Cache the measured state by stamp; compute when its reference is here."""
        try:
            js = conv.read_joint_state(msg, self.joints)
        except InputError as err:
            self._reject(err)
            return
        stamp = conv.from_time(msg.header.stamp)
        if self.mode == 'lockstep':
            self.states[stamp] = (js['position'], js['velocity'])
            self._compute_ready()
        elif self.latest_reference is not None:
            self._compute(stamp, js['position'], js['velocity'], self.latest_reference)

    def on_reference(self, msg: JointTrajectory):
        """Cache the reference by stamp (lockstep) or as the latest (realtime)."""
        try:
            ref = conv.read_reference(msg, self.joints)
        except InputError as err:
            self._reject(err)
            return
        if self.mode == 'lockstep':
            self.references[conv.from_time(msg.header.stamp)] = ref
            self._compute_ready()
        else:
            self.latest_reference = ref

    # --- one place computes ------------------------------------------------------------
    def _compute_ready(self):
        for stamp in sorted(set(self.states) & set(self.references)):
            q, v = self.states.pop(stamp)
            self._compute(stamp, q, v, self.references.pop(stamp))
        if self.last_stamp is not None:
            for cache in (self.states, self.references):
                for old in [s for s in cache if s <= self.last_stamp]:
                    del cache[old]

    def _compute(self, stamp, q, v, ref):
        if self.last_stamp is not None and stamp <= self.last_stamp:
            self._reject(InputError(f'stamp {stamp} ns is not after the last one '
                                    f'({self.last_stamp} ns)'))
            return
        try:
            out = self.controller.update(stamp * 1e-9, q, v, ref)
        except InputError as err:
            self._reject(err)
            return
        self.last_stamp = stamp
        self.pub_command.publish(conv.command(out.tau, self.joints))
        self.pub_state.publish(conv.controller_state(
            stamp, self.joints, e1=out.e1, e2=out.e2, s=out.s, phi_hat=out.phi_hat,
            tau=out.tau))

    def _reject(self, err):
        self.rejected += 1
        self.get_logger().warn(f'rejected input: {err}', throttle_duration_sec=1.0)

    # --- live gains --------------------------------------------------------------------
    def _candidate(self, params):
        values = current(self, CONTROLLER)
        values.update({p.name: plain(p.value) for p in params})
        return values

    def _validate_parameters(self, params):
        try:
            gains_from_params(self._candidate(params), self.config.kind)
        except ConfigError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params):
        gains = gains_from_params(current(self, CONTROLLER), self.config.kind)
        if gains != self.controller.gains:
            self.controller.set_gains(gains)
            self.get_logger().info(f'new gains: {gains}')


def main(args=None):
    """Entry point of ``ros2 run twolink_ros controller``."""
    return run(ControllerNode, args)
