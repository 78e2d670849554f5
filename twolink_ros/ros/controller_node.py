"""
ABSMC controller node (or a baseline, by ``type``), publishing effort commands.

Subscribes ``joint_states`` and ``reference``; publishes the torque on ``~/commands``,
as std_msgs/Float64MultiArray in the order of ``joints`` (ros2_control's
effort_controllers/JointGroupEffortController and forward_command_controller) or, with
``command_format: joint_state``, as sensor_msgs/JointState with names and efforts. Its
internal signals go to ``~/state`` and its health to /diagnostics.

The reference is a JointTrajectory; each of its points is valid at header stamp +
time_from_start (one point per message, or a window of them published ahead).
lockstep: computes once per stamp, when the joint state and the reference point of
that stamp have both arrived (``core.lockstep.StampJoin``; sim time stands still
meanwhile, so there is no watchdog).
realtime: computes on every joint state with the newest reference message, at the
point valid at the state's stamp (its last point held past its end); a watchdog on the
steady clock (``core.safety.InputWatchdog``) sends the safe command while joint_states
or the reference are older than their timeout, and says so. What is taken, which
command goes out and what is counted and logged is decided by
``core.command_guard.CommandGuard`` (tested without a graph); this node is its rclpy
wiring. Re-acquisition: the first
fresh joint state resumes control; a joint state whose position its velocities cannot
explain is rejected (``core.safety.StateGate``), and like a reference that jumped, or
resumed after a gap, taken once ``reacquire_samples`` samples in a row continue each
other (``core.safety.ReferenceGate``); every command moves from the last one sent by at
most ``max_torque_step`` (``core.safety.CommandRamp``: control resuming ramps in), and
the law integrates nothing over an interval whose command was bounded or not its own
(``skip_interval``). A live change of a safety parameter is logged at WARN and on
/diagnostics. lockstep: a run whose tracking error exceeds a turn
(``core.stability.DIVERGENCE_BOUND``) stops with exit code 1 (the arm is lost).
The inputs are subscribed best-effort (``profiles.input_qos``): reliable and best-effort
publishers both match; the params file may override it
(``qos_overrides.<topic>.subscription.reliability``).
lockstep: one graph's plant and trajectory feed the controller; a second publisher on
joint_states or reference, or a second, different joint state for one stamp, means two
graphs share the domain: the node stops with exit code 1 and says why on one line.

Every input is checked where it enters (names, lengths, finiteness, stamp order,
future and old stamps, reference jumps, realtime: positions their velocities cannot
explain); a rejected message is logged (throttled) and counted, never used. Every
command is saturated at ``torque_limit`` and is finite.
Gains can be changed live (``ros2 param set``); gains that violate eq. (56), are
non-positive or non-finite, or certainly saturate every command
(``core.stability.check_known_gains``) are refused with the reason and the old gains
stay; a k2 below the estimated stability boundary is logged at WARN.
"""

import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.node import Node
from rclpy.qos_overriding_options import InvalidQosOverridesError
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from twolink_ros.core import topics
from twolink_ros.core.builders import (controller_from_params, gains_from_params, node_joints,
                                       safety_from_params)
from twolink_ros.core.command_guard import CommandGuard, ERROR, OK, REJECTED, WARN
from twolink_ros.core.controllers import make_controller
from twolink_ros.core.errors import ConfigError, InputError
from twolink_ros.core.lockstep import CONFLICT, LATEST, NEW, SAME, StampJoin
from twolink_ros.core.params import CONTROLLER
from twolink_ros.core.stability import check_known_gains
from twolink_ros.core.topics import STATE_FIELDS
from twolink_ros.core.windows import SampleWindow
from twolink_ros.formats import cdr
from twolink_ros.ros import conversions as conv
from twolink_ros.ros import profiles
from twolink_ros.ros.node_main import run
from twolink_ros.ros.parameters import current, declare, plain
from twolink_ros.ros.profiles import counted

DIAGNOSTIC_LEVELS = {OK: DiagnosticStatus.OK, WARN: DiagnosticStatus.WARN,
                     ERROR: DiagnosticStatus.ERROR}
# lockstep: joint states of this many computed stamps are kept to tell a repeated one
# from a second, different one (a second graph's plant) for the same stamp.
RECENT_STATES = 64


class ControllerNode(Node):
    """Thin shell over a core Controller: callbacks check and cache, ``_compute`` computes."""

    executor_kind = 'events'  # node_main: the C++ EventsExecutor (no Python wait set)

    def __init__(self, **node_options):
        super().__init__('controller', **node_options)
        p = declare(self, CONTROLLER, 'controller')
        self.joints = node_joints('controller', p)  # the model has as many
        self.mode = p['mode']
        self.config = controller_from_params(p)
        safety = safety_from_params(p)
        self.controller = make_controller(self.config)
        self.command_format = p['command_format']
        self.done = False       # node_main: stop spinning (lockstep: a second graph)
        self.exit_code = 0
        self.foreign = None     # lockstep: (topic, since) of a second publisher on an input
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        msg_type = Float64MultiArray if self.command_format == 'float64_multi_array' \
            else JointState
        # QoS by the topic table (core.topics.TOPICS): ~/commands is COMMANDS, ~/state is
        # CONTROLLER_STATE under the default node name.
        self.pub_command = profiles.create_output(self, msg_type, topics.COMMANDS_PRIVATE,
                                                  topics.COMMANDS, self.mode)
        # ~/state is published only while someone listens (counted by matched events).
        self.state_listeners = 0
        self.pub_state = profiles.create_output(
            self, JointState, topics.CONTROLLER_STATE_PRIVATE, topics.CONTROLLER_STATE,
            self.mode, event_callbacks=PublisherEventCallbacks(matched=self._on_state_matched))
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                     profiles.qos_of(topics.DIAGNOSTICS,
                                                                     self.mode))
        # joint_states are taken as bytes and decoded by twolink_ros.formats.cdr (rclpy's message
        # objects cost more per tick than the law); other encodings go through rclpy.
        self._subscribe(JointState, topics.JOINT_STATES, self.on_joint_state, raw=True)
        self._joint_state_names = {}  # cdr.decode_joint_state's cache
        # The command and state messages are serialised once and rewritten each step.
        zeros = [0.0] * len(self.joints)
        if self.command_format == 'float64_multi_array':
            command = cdr.Float64ArrayBytes(serialize_message(conv.command(zeros, self.joints)),
                                            len(zeros))
            self._encode_command = lambda stamp, values: command.encode(values)
        else:
            command = cdr.JointStateBytes(serialize_message(
                conv.joint_state(0, self.joints, effort=zeros)))
            self._encode_command = lambda stamp, values: command.encode(stamp, (), (), values)
        self._state_bytes = cdr.JointStateBytes(serialize_message(conv.controller_state(
            0, self.joints, **dict.fromkeys(STATE_FIELDS, zeros))))
        self._subscribe(JointTrajectory, topics.REFERENCE, self.on_reference, raw=True)

        # lockstep: joint states and reference points joined by stamp (core.lockstep);
        # the states of the last RECENT_STATES computed stamps are kept.
        self.join = StampJoin({'state': SAME, 'reference': LATEST}, history=RECENT_STATES)
        self.guard = CommandGuard(self.controller, safety, self.joints, self.mode,
                                  publish=self._publish_command, log=self._log,
                                  fail=self._fail)

        steady = self._steady
        if self.mode == 'realtime':
            period = min(safety.state_timeout, safety.reference_timeout) / 4.0
            self.create_timer(period, self._watchdog, clock=steady)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)
        self.rate = p['rate']
        for warning in check_known_gains(self.controller, self.rate):
            self.get_logger().warn(warning)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.get_logger().info(f'{self.config.kind} controller on {list(self.joints)}, '
                               f'{self.mode}; commands ({self.command_format}) on '
                               f'{self.pub_command.topic_name}')

    def _subscribe(self, msg_type, topic, callback, raw=False):
        """Subscribe an input: QoS of ``profiles.input_qos``, overridable (ROS convention)."""
        events = None
        if self.mode == 'lockstep':
            events = SubscriptionEventCallbacks(
                matched=lambda info: self._on_matched(topic, info))
        try:
            return self.create_subscription(
                msg_type, topic, callback, profiles.input_qos(self.mode),
                qos_overriding_options=profiles.input_overrides(), event_callbacks=events,
                raw=raw)
        except (InvalidParameterTypeException, InvalidQosOverridesError, RuntimeError,
                AttributeError, TypeError, ValueError, AssertionError) as err:
            # rclpy's message for a bad qos_overrides.* value; one line, exit 2.
            raise ConfigError(f'controller.qos_overrides of {self.resolve_topic_name(topic)}'
                              f': {err}') from None

    def _on_state_matched(self, info):
        self.state_listeners = info.current_count

    def _on_matched(self, topic, info):
        # lockstep: exactly one publisher (the plant, the trajectory node) feeds an input.
        if info.current_count > 1 and self.foreign is None:
            # Nothing more is computed; the names of the publishers' nodes may come a
            # little after the match: the report waits for them (at most 1 s).
            self.foreign = (self.resolve_topic_name(topic), time.monotonic())
            self._foreign_timer = self.create_timer(0.05, self._report_foreign,
                                                    clock=self._steady)

    def _report_foreign(self):
        topic, since = self.foreign
        names = profiles.endpoint_nodes(self.get_publishers_info_by_topic(topic))
        if profiles.UNNAMED_NODE in names and time.monotonic() - since < 1.0:
            return
        self._foreign_timer.cancel()
        self._fail(f'{counted(len(names), "publisher")} on {topic} (another graph on this '
                   f'ROS_DOMAIN_ID?); publishers: {", ".join(names)}')

    def _fail(self, reason):
        """Stop the node with exit code 1 (node_main), the reason on one line."""
        if self.done:
            return
        self.done, self.exit_code = True, 1
        # As the plant does (its _abort): the log, and one line for `twolink run`.
        self.get_logger().error(f'lockstep run stopped: {reason}')
        print(f'[controller] error: lockstep run stopped: {reason}', file=sys.stderr,
              flush=True)

    def _new_lockstep_state(self, stamp, q, v) -> bool:
        """Join a state; True if new; ignore a repeat; fail on a second, different one."""
        verdict = self.join.offer('state', stamp, (q, v))
        if verdict == CONFLICT:
            seen = self.join.previous
            before = (f'q {list(seen[0])}' if seen is not None
                      else 'a state already computed')
            self._fail(f'a second, different joint state for stamp {stamp} ns (q '
                       f'{list(q)} after {before}) on '
                       f'{self.resolve_topic_name(topics.JOINT_STATES)} '
                       '(another graph on this ROS_DOMAIN_ID?)')
        return verdict == NEW  # a repeat: the same sample again, nothing new

    # --- callbacks check and store -----------------------------------------------------
    def on_joint_state(self, data: bytes):
        """Check and cache the measured state (serialised); compute when its reference is here."""
        if self.done or self.foreign:
            return
        realtime = self.mode == 'realtime'
        try:
            fields = self._joint_state_fields(data)
            q, v = conv.joint_state_floats(fields, self.joints)
            stamp = fields.stamp_ns
            self.guard.check_state(stamp, q, v, self._now_ns() if realtime else None)
        except InputError as err:
            self.guard.reject(err)
            return
        if not realtime:
            if self._new_lockstep_state(stamp, q, v):
                self._compute_ready()
            return
        # Plausibility (realtime: a real arm's measurement; the lockstep plant is ours).
        ref = self.guard.state_in(stamp, q, v, time.monotonic())
        if ref is not None:
            self._compute(stamp, q, v, ref)

    def _joint_state_fields(self, data: bytes) -> cdr.JointStateFields:
        if cdr.is_plain_cdr_le(data):
            try:
                return cdr.decode_joint_state(data, self._joint_state_names)
            except cdr.MalformedMessage as err:
                raise InputError(f'joint_states: malformed message ({err})') from None
        msg = conv.deserialize(data, JointState, 'joint_states')  # another encoding
        return cdr.JointStateFields(conv.from_time(msg.header.stamp), tuple(msg.name),
                                    tuple(msg.position), tuple(msg.velocity),
                                    tuple(msg.effort))

    def on_reference(self, msg):
        """Check and cache every point by stamp (lockstep) or the window (realtime)."""
        if self.done or self.foreign:
            return
        realtime = self.mode == 'realtime'
        try:
            msg = conv.message(msg, JointTrajectory, 'reference')  # raw: malformed counted
            stamps, ref = conv.read_trajectory(msg, self.joints)
            # ROS convention (joint_trajectory_controller): a zero stamp means "start now".
            zero_stamp = msg.header.stamp.sec == 0 and msg.header.stamp.nanosec == 0
            stamps = self.guard.check_reference(stamps, ref, zero_stamp,
                                                self._now_ns() if realtime else None)
        except InputError as err:
            self.guard.refuse_reference(err)
            return
        if not self.guard.take_reference(ref['positions']):
            return  # not used: the tracked reference, if any, stays until its timeout
        # One point: (q_d1, q_d2, dq_d1, dq_d2, ddq_d1, ddq_d2), as Controller.step takes it.
        samples = [tuple(row) for row in np.hstack(
            (ref['positions'], ref['velocities'], ref['accelerations'])).tolist()]
        if self.mode == 'lockstep':
            # Points of steps already computed are dropped by the join.
            self.join.offer_window('reference', stamps, samples)
            self._compute_ready()
        else:
            self.guard.reference_window(SampleWindow(stamps, samples), time.monotonic())

    # --- one place computes ------------------------------------------------------------
    def _compute_ready(self):
        # The join scans the few states waiting for their reference point; the
        # reference may hold a window ahead, only looked up.
        join = self.join
        for stamp in join.ready_stamps():
            values = join.take(stamp)
            q, v = values['state']
            if self._compute(stamp, q, v, values['reference']):
                join.done(stamp)  # keeps the state, forgets everything up to the stamp

    def _compute(self, stamp, q, v, ref) -> bool:
        """Compute and publish the command of ``stamp``; False if the input is refused."""
        computed = self.guard.compute(stamp, q, v, ref)
        if computed is None:
            return False
        if self.mode == 'realtime' and not self.state_listeners:
            return True  # volatile in realtime: a sample nobody reads is dropped anyway
        out, tau = computed
        # Positions in the order of conv.controller_state: STATE_FIELDS, then joints.
        self.pub_state.publish(self._state_bytes.encode(
            stamp, [*out.e1, *out.e2, *out.s, *out.phi_hat, *tau], (), ()))
        return True

    def _publish_command(self, stamp, values):
        # Always finite (core.command_guard): a list of floats, one per joint.
        self.pub_command.publish(self._encode_command(stamp, values))

    def _now_ns(self) -> int:
        # Without sim time the node's clock is the system clock: one cheap read.
        clock = self.get_clock()
        return clock.now().nanoseconds if clock.ros_time_is_active else time.time_ns()

    # --- safety (decided by self.guard) ------------------------------------------------
    def _watchdog(self):
        self.guard.tick(time.monotonic(), self._now_ns())

    def _log(self, level, text):
        logger = self.get_logger()
        if level == REJECTED:
            logger.warn(text, throttle_duration_sec=1.0)
        elif level == WARN:
            logger.warn(text)
        else:
            logger.info(text)

    def _publish_diagnostics(self):
        # The full name: two arms in two namespaces share /diagnostics.
        diagnosis = self.guard.diagnosis()
        status = DiagnosticStatus(
            name=f'{self.get_fully_qualified_name()}: {self.config.kind}', hardware_id='twolink',
            level=DIAGNOSTIC_LEVELS[diagnosis.level], message=diagnosis.message)
        status.values = [KeyValue(key=k, value=str(v)) for k, v in diagnosis.values.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diagnostics.publish(msg)

    # --- live gains --------------------------------------------------------------------
    def _candidate(self, params):
        values = current(self, CONTROLLER)
        values.update({p.name: plain(p.value) for p in params})
        return values

    def _validate_parameters(self, params):
        try:
            candidate = self._candidate(params)
            gains = gains_from_params(candidate, self.config.kind)
            self.controller.check_gains(gains)
            check_known_gains(self.controller, self.rate, gains)
            safety_from_params(candidate)
        except ConfigError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params):
        values = current(self, CONTROLLER)
        gains = gains_from_params(values, self.config.kind)
        if gains != self.controller.gains:
            self.controller.set_gains(gains)
            self.get_logger().info(f'new gains: {gains}')
            for warning in check_known_gains(self.controller, self.rate):
                self.get_logger().warn(warning)
        if self.guard.set_safety(safety_from_params(values)):
            # A safety changed on a running arm: said loudly, and on /diagnostics at once.
            self._publish_diagnostics()


def main(args=None):
    """Entry point of ``ros2 run twolink_ros controller``."""
    return run(ControllerNode, args)
