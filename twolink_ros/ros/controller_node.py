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
that stamp have both arrived (sim time stands still meanwhile, so there is no
watchdog).
realtime: computes on every joint state with the newest reference message, at the
point valid at the state's stamp (its last point held past its end); a watchdog on the
steady clock sends the safe command while joint_states or the reference are older than
their timeout, and says so; fresh data resumes control.

Every input is checked where it enters (names, lengths, finiteness, stamp order,
future stamps, reference jumps); a rejected message is logged (throttled) and counted,
never used. Every command is saturated at ``torque_limit`` and is finite.
Gains can be changed live (``ros2 param set``); gains that violate eq. (56), are
non-positive or non-finite are refused with the reason and the old gains stay.
"""

import array
import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from twolink_ros.core.controllers import make_controller
from twolink_ros.core.errors import ConfigError, InputError
from twolink_ros.core.params import (CONTROLLER, controller_from_params, gains_from_params,
                                     joints_from_params, safety_from_params)
from twolink_ros.core.references import ReferenceSample
from twolink_ros.core.safety import check_magnitude, check_reference_jump, safe_torque
from twolink_ros.core.windows import SampleWindow
from twolink_ros.names import STATE_FIELDS
from twolink_ros.ros import conversions as conv
from twolink_ros.ros import topics
from twolink_ros.ros.node_main import run
from twolink_ros.ros.parameters import current, declare, plain

COUNTERS = ('steps', 'rejected_inputs', 'saturated_steps', 'safe_commands', 'stale_events')


class ControllerNode(Node):
    """Thin shell over a core Controller: callbacks check and cache, ``_compute`` computes."""

    executor_kind = 'events'  # node_main: the C++ EventsExecutor (no Python wait set)

    def __init__(self):
        super().__init__('controller')
        p = declare(self, CONTROLLER, 'controller')
        self.joints = joints_from_params(p)
        self.mode = p['mode']
        self.config = controller_from_params(p)
        self.safety = safety_from_params(p)
        self.controller = make_controller(self.config)
        self.command_format = p['command_format']
        qos = topics.control_qos(self.mode)
        msg_type = Float64MultiArray if self.command_format == 'float64_multi_array' \
            else JointState
        self.pub_command = self.create_publisher(msg_type, topics.COMMANDS_PRIVATE, qos)
        self.pub_state = self.create_publisher(JointState, topics.CONTROLLER_STATE_PRIVATE,
                                               topics.monitor_qos(self.mode))
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                     topics.MONITOR_QOS)
        self.create_subscription(JointState, topics.JOINT_STATES, self.on_joint_state, qos)
        # The command and state messages are built once and refilled each step.
        self._command_msg = conv.command(np.zeros(len(self.joints)), self.joints)
        self._state_msg = conv.controller_state(
            0, self.joints, **{f: np.zeros(len(self.joints)) for f in STATE_FIELDS})
        self.create_subscription(JointTrajectory, topics.REFERENCE, self.on_reference, qos)

        self.states = {}        # lockstep: stamp ns -> (q, v)
        self.references = {}    # lockstep: stamp ns -> ReferenceSample, in stamp order
        self.latest_reference = None  # realtime: SampleWindow of ReferenceSample
        self.last_reference_q = None
        self.last_state = None  # (q, v) of the last accepted joint state
        self.last_state_stamp = None
        self.last_stamp = None  # stamp of the last computed command
        self.state_rx = self.reference_rx = None   # steady receive times [s]
        self.stale = None       # what is stale, or None
        self.counters = dict.fromkeys(COUNTERS, 0)
        self.last_error = None
        self.last_e1 = np.zeros(2)
        self._window = {'rejected': 0, 'saturated': 0, 'max_e1': np.zeros(2)}

        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self.mode == 'realtime':
            period = min(self.safety.state_timeout, self.safety.reference_timeout) / 4.0
            self.create_timer(period, self._watchdog, clock=steady)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.get_logger().info(f'{self.config.kind} controller on {list(self.joints)}, '
                               f'{self.mode}; commands ({self.command_format}) on '
                               f'{self.pub_command.topic_name}')

    # --- callbacks check and store -----------------------------------------------------
    def on_joint_state(self, msg: JointState):
        """Check and cache the measured state; compute when its reference is here."""
        try:
            js = conv.read_joint_state(msg, self.joints)
            for field in ('position', 'velocity'):
                check_magnitude(f'joint_states.{field}', js[field])
            stamp = conv.from_time(msg.header.stamp)
            if self.mode == 'realtime':
                self._check_realtime_stamp(stamp)
        except InputError as err:
            self._reject(err)
            return
        q, v = js['position'], js['velocity']
        if self.mode == 'lockstep':
            self.states[stamp] = (q, v)
            self._compute_ready()
            return
        self.last_state, self.last_state_stamp = (q, v), stamp
        self.state_rx = time.monotonic()
        if self._reference_fresh():
            self._compute(stamp, q, v, self.latest_reference.at(stamp))

    def on_reference(self, msg: JointTrajectory):
        """Check and cache every point by stamp (lockstep) or the window (realtime)."""
        try:
            stamps, ref = conv.read_trajectory(msg, self.joints)
            for field, x in ref.items():
                check_magnitude(f'reference.{field}', x)
            check_reference_jump(self.last_reference_q, ref['positions'],
                                 self.safety.max_reference_jump)
        except InputError as err:
            self._reject(err)
            return
        self.last_reference_q = ref['positions'][-1]
        samples = [ReferenceSample(*rows) for rows in
                   zip(ref['positions'], ref['velocities'], ref['accelerations'])]
        if self.mode == 'lockstep':
            # Points of steps already computed can never be used.
            last = -1 if self.last_stamp is None else self.last_stamp
            self.references.update((s, r) for s, r in zip(stamps, samples) if s > last)
            self._compute_ready()
        else:
            self.latest_reference = SampleWindow(stamps, samples)
            self.reference_rx = time.monotonic()

    def _check_realtime_stamp(self, stamp):
        if self.last_state_stamp is not None and stamp <= self.last_state_stamp:
            raise InputError(f'joint_states stamp {stamp} ns is not after the last one '
                             f'({self.last_state_stamp} ns)')
        ahead = stamp - self.get_clock().now().nanoseconds
        if ahead > self.safety.max_future_stamp * 1e9:
            raise InputError(f'joint_states stamp is {ahead * 1e-9:.3f} s in the future')

    # --- one place computes ------------------------------------------------------------
    def _compute_ready(self):
        # states holds the few joint states still waiting for their reference point;
        # references may hold a window ahead, so it is only looked up, never scanned.
        for stamp in sorted(s for s in self.states if s in self.references):
            q, v = self.states.pop(stamp)
            self._compute(stamp, q, v, self.references.pop(stamp))
        if self.last_stamp is not None:
            for old in [s for s in self.states if s <= self.last_stamp]:
                del self.states[old]
            refs = self.references
            while refs and next(iter(refs)) <= self.last_stamp:  # oldest first
                del refs[next(iter(refs))]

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
        signals = (*out.tau.tolist(), *out.s.tolist(), *out.phi_hat.tolist())
        if not all(map(math.isfinite, signals)):
            # Never keep a state that made a non-finite signal: restart the estimate.
            self.controller.reset()
            self._reject(InputError('non-finite control signal: controller state reset'))
            return
        self.last_stamp = stamp
        self._publish_command(stamp, out.tau)  # first: the plant waits for it
        self.counters['steps'] += 1
        if out.saturated.any():
            self.counters['saturated_steps'] += 1
            self._window['saturated'] += 1
        self.last_e1 = out.e1
        self._window['max_e1'] = np.maximum(self._window['max_e1'], np.abs(out.e1))
        if self.stale is not None:
            self.get_logger().info(f'{self.stale} fresh again: control resumed')
            self.stale = None
        if self.mode == 'realtime' and self.pub_state.get_subscription_count() == 0:
            return  # volatile in realtime: a sample nobody reads is dropped by DDS anyway
        self.pub_state.publish(conv.fill_controller_state(
            self._state_msg, stamp, **{f: getattr(out, f) for f in STATE_FIELDS}))

    def _publish_command(self, stamp, tau):
        values = tau.tolist()
        if not all(map(math.isfinite, values)):  # unreachable by construction; never NaN
            values = [0.0] * len(self.joints)
        if self.command_format == 'float64_multi_array':
            msg = self._command_msg
            msg.data = array.array('d', values)
            self.pub_command.publish(msg)
        else:
            self.pub_command.publish(conv.joint_state(stamp, self.joints, effort=values))

    # --- safety ------------------------------------------------------------------------
    def _reference_fresh(self) -> bool:
        # A window covers its span ahead: it goes stale reference_timeout after its end.
        return (self.reference_rx is not None and time.monotonic() - self.reference_rx
                <= self.latest_reference.span_ns * 1e-9 + self.safety.reference_timeout)

    def _watchdog(self):
        now = time.monotonic()
        stale = None
        if self.state_rx is None or now - self.state_rx > self.safety.state_timeout:
            stale = 'joint_states'
        elif not self._reference_fresh():
            stale = 'reference'
        if stale is None or self.counters['steps'] == 0 and self.state_rx is None:
            return  # nothing is stale, or nothing ever arrived (no arm to protect yet)
        if self.stale != stale:
            self.counters['stale_events'] += 1
            self.get_logger().warn(f'{stale} stale: sending the safe command '
                                   f'({self.safety.safe_mode})')
            self.stale = stale
        q, v = self.last_state if self.last_state is not None else (None, None)
        if stale == 'joint_states' and v is not None:
            v = np.zeros_like(v)  # dq is no longer measured: no damping from a stale one
        tau = safe_torque(self.safety, self.controller.model, q, v,
                          self.controller.torque_limit, self.config.gravity_compensation)
        self.counters['safe_commands'] += 1
        self._publish_command(self.get_clock().now().nanoseconds, tau)

    def _reject(self, err):
        self.counters['rejected_inputs'] += 1
        self._window['rejected'] += 1
        self.last_error = str(err)
        self.get_logger().warn(f'rejected input: {err}', throttle_duration_sec=1.0)

    def _publish_diagnostics(self):
        status = DiagnosticStatus(name=f'{self.get_name()}: {self.config.kind}',
                                  hardware_id='twolink')
        w = self._window
        if self.stale is not None:
            status.level, status.message = DiagnosticStatus.ERROR, f'{self.stale} stale'
        elif w['saturated']:
            status.level, status.message = DiagnosticStatus.WARN, 'saturating'
        elif w['rejected']:
            status.level, status.message = DiagnosticStatus.WARN, 'rejected input'
        else:
            status.level, status.message = DiagnosticStatus.OK, 'tracking'
        values = {**self.counters,
                  **{f'{j} |e1| [rad]': f'{abs(e):.6g}'
                     for j, e in zip(self.joints, self.last_e1)},
                  **{f'{j} max |e1| last 1 s [rad]': f'{e:.6g}'
                     for j, e in zip(self.joints, w['max_e1'])},
                  'last rejected input': self.last_error or ''}
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diagnostics.publish(msg)
        self._window = {'rejected': 0, 'saturated': 0, 'max_e1': np.zeros(2)}

    # --- live gains --------------------------------------------------------------------
    def _candidate(self, params):
        values = current(self, CONTROLLER)
        values.update({p.name: plain(p.value) for p in params})
        return values

    def _validate_parameters(self, params):
        try:
            candidate = self._candidate(params)
            gains_from_params(candidate, self.config.kind)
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
        self.safety = safety_from_params(values)


def main(args=None):
    """Entry point of ``ros2 run twolink_ros controller``."""
    return run(ControllerNode, args)
