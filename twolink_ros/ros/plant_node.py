"""Plant simulator node: the paper's arm, publishing sensor_msgs/JointState.

lockstep (default): the plant owns time. It publishes /clock and joint_states for step
k, waits until the command and the disturbance for step k have arrived, integrates one
period and publishes step k+1. A silent input is reported by the name of the node that
should send it. Stops after ``duration`` s of sim time.

realtime: a wall-clock timer at ``rate`` integrates the real elapsed time holding the
latest command (zero-order hold), as a real arm does; a command older than
``command_timeout`` is replaced by zero torque. Late/missing commands are counted.
"""

import time

from geometry_msgs.msg import WrenchStamped
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from twolink_ros.core.errors import InputError
from twolink_ros.core.params import PLANT, joints_from_params, plant_from_params
from twolink_ros.core.plant import PlantSimulator
from twolink_ros.ros import conversions as conv
from twolink_ros.ros import topics
from twolink_ros.ros.node_main import run
from twolink_ros.ros.parameters import declare


class PlantNode(Node):
    """Thin shell over ``PlantSimulator``: inputs cached by callbacks, one step function."""

    executor_kind = 'events'  # node_main: the C++ EventsExecutor (no Python wait set)

    def __init__(self):
        super().__init__('plant')
        p = declare(self, PLANT, 'plant')
        self.joints = joints_from_params(p)
        self.config = plant_from_params(p)
        self.mode = p['mode']
        self.sim = PlantSimulator(self.config)
        self.period_ns = self.config.period_ns
        self.last_step = int(round(p['duration'] * self.config.rate)) or None
        self.input_timeout = p['input_timeout']
        self.command_timeout_ns = int(p['command_timeout'] * 1e9)
        self.wait_disturbance = p['disturbance_input']
        self.wait_tip = p['tip_wrench_input']
        self.wait_subscribers = p['wait_for_subscribers']
        self.done = False
        self.exit_code = 0

        qos = topics.control_qos(self.mode)
        self.pub_state = self.create_publisher(JointState, topics.JOINT_STATES, qos)
        self.pub_truth = self.create_publisher(JointState, topics.LUMPED_DISTURBANCE_PRIVATE,
                                               topics.monitor_qos(self.mode))
        self.pub_clock = (self.create_publisher(ClockMsg, topics.CLOCK, qos)
                          if self.mode == 'lockstep' else None)
        self.sub_command = self.create_subscription(Float64MultiArray, topics.COMMANDS,
                                                    self.on_command, qos)
        self.sub_disturbance = self.create_subscription(
            JointState, topics.DISTURBANCE_TORQUE, self.on_disturbance, qos)
        self.sub_tip = self.create_subscription(WrenchStamped, topics.DISTURBANCE_TIP,
                                                self.on_tip, qos)

        self.k = 0
        self.command = None          # lockstep: command for step k; realtime: latest
        self.command_stamp_ns = None
        self.tau_applied = np.zeros(2)
        self.tau_d = {}              # stamp ns -> disturbance torque
        self.tip = {}                # stamp ns -> extra tip force
        self.latest_tau_d = np.zeros(2)
        self.latest_tip = np.zeros(2)
        self.counters = {'rejected_inputs': 0, 'late_commands': 0, 'stale_commands': 0}
        self._waiting_since = None
        self._last_warn = 0.0

        if self.mode == 'lockstep':
            self.get_logger().info('lockstep: waiting for the controller and disturbance '
                                   'injector to connect')
            # Wall-clock timers: sim time stands still until the plant starts it.
            steady = Clock(clock_type=ClockType.STEADY_TIME)
            self._start_timer = self.create_timer(0.05, self._try_start, clock=steady)
            self._watch_timer = self.create_timer(1.0, self._report_silent_inputs,
                                                  clock=steady)
        else:
            self._last_tick_ns = None
            self._new_command = False
            self.create_timer(1.0 / self.config.rate, self._realtime_tick)
            self.create_timer(5.0, self._report_counters)

    # --- callbacks store ---------------------------------------------------------------
    def on_command(self, msg: Float64MultiArray):
        """Cache the effort command; malformed ones are rejected and counted."""
        try:
            tau = conv.read_command(msg, len(self.joints))
        except InputError as err:
            self._reject(err)
            return
        if self.mode == 'lockstep':
            if self.command is not None:
                self._reject(InputError(f'second command for step {self.k}'))
                return
            self.command = tau
            self._maybe_advance()
        else:
            self.command = tau
            self.command_stamp_ns = self.get_clock().now().nanoseconds
            self._new_command = True

    def on_disturbance(self, msg: JointState):
        """Cache the joint disturbance torque by stamp."""
        try:
            tau_d = conv.read_joint_state(msg, self.joints, ('effort',), 'disturbance')['effort']
        except InputError as err:
            self._reject(err)
            return
        if self.mode == 'lockstep':
            self.tau_d[conv.from_time(msg.header.stamp)] = tau_d
            self._maybe_advance()
        else:
            self.latest_tau_d = tau_d

    def on_tip(self, msg: WrenchStamped):
        """Cache the extra tip force (x, y) by stamp."""
        force = np.array([msg.wrench.force.x, msg.wrench.force.y])
        if not np.all(np.isfinite(force)):
            self._reject(InputError(f'tip wrench: non-finite force {force.tolist()}'))
            return
        if self.mode == 'lockstep':
            self.tip[conv.from_time(msg.header.stamp)] = force
            self._maybe_advance()
        else:
            self.latest_tip = force

    # --- lockstep ----------------------------------------------------------------------
    def _missing_connections(self):
        missing = []
        have = self.pub_state.get_subscription_count()
        if have < self.wait_subscribers:
            missing.append(f'{self.wait_subscribers - have} more subscriber(s) on '
                           f'{self.pub_state.topic_name}')
        for sub, needed in ((self.sub_command, True), (self.sub_disturbance,
                                                        self.wait_disturbance),
                            (self.sub_tip, self.wait_tip)):
            if needed and self.count_publishers(sub.topic_name) < 1:
                missing.append(f'a publisher on {sub.topic_name}')
        if self.pub_clock.get_subscription_count() < 1:
            missing.append('a subscriber on /clock')
        return missing

    def _try_start(self):
        missing = self._missing_connections()
        if missing:
            now = time.monotonic()
            if now - self._last_warn > 5.0:
                self._last_warn = now
                self.get_logger().info('waiting for ' + ', '.join(missing))
            return
        self._start_timer.cancel()
        self.get_logger().info(f'lockstep start: {self.config.rate:g} Hz, '
                               f'{self.last_step or "unbounded"} steps')
        self._publish_step()

    def _stamp(self) -> int:
        return self.k * self.period_ns

    def _publish_step(self):
        stamp = self._stamp()
        self._waiting_since = time.monotonic()
        self.pub_clock.publish(ClockMsg(clock=conv.to_time(stamp)))
        self._publish_state(stamp)

    def _publish_state(self, stamp):
        self.pub_state.publish(conv.joint_state(stamp, self.joints, self.sim.q, self.sim.v,
                                                self.tau_applied))

    def _publish_truth(self, stamp, tau_d, tip):
        phi = self.sim.lumped_disturbance(self.sim.q, self.sim.v, tau_d, tip)
        self.pub_truth.publish(conv.joint_state(stamp, self.joints, effort=phi))

    def _maybe_advance(self):
        """Advance one period once every input of step k is here (the one compute site)."""
        stamp = self._stamp()
        if self.command is None or self.done or self._waiting_since is None:
            return
        if self.wait_disturbance and stamp not in self.tau_d:
            return
        if self.wait_tip and stamp not in self.tip:
            return
        tau_d = self.tau_d.pop(stamp, np.zeros(2))
        tip = self.tip.pop(stamp, np.zeros(2))
        tau, self.command = self.command, None
        # Ground truth of step k needs the disturbance of step k, as the offline run has it.
        self._publish_truth(stamp, tau_d, tip)
        if self.last_step is not None and self.k >= self.last_step:
            self._finish()
            return
        dt = self.period_ns * 1e-9
        self.sim.step(stamp * 1e-9, dt, tau, tau_d, tip)
        self.tau_applied = tau
        self.k += 1
        if self.k % int(self.config.rate) == 0:
            self._log_progress()
        self._drop_older_than(self._stamp())
        self._publish_step()

    def _drop_older_than(self, stamp):
        for cache in (self.tau_d, self.tip):
            for old in [s for s in cache if s < stamp]:
                del cache[old]

    def _log_progress(self):
        now = time.monotonic()
        last = getattr(self, '_progress_mark', None)
        self._progress_mark = (now, self.k)
        speed = '' if last is None else f', {(self.k - last[1]) / (now - last[0]):.0f} steps/s'
        self.get_logger().info(f't = {self._stamp() * 1e-9:.1f} s{speed}')

    def _finish(self):
        self.get_logger().info(f'run complete: {self.k} steps, t = {self._stamp() * 1e-9:g} s, '
                               f'rejected inputs: {self.counters["rejected_inputs"]}')
        self.done = True

    def _report_silent_inputs(self):
        if self._waiting_since is None or self.done:
            return
        waited = time.monotonic() - self._waiting_since
        if waited < self.input_timeout:
            return
        stamp = self._stamp()
        silent = []
        if self.command is None:
            silent.append(self.sub_command.topic_name)
        if self.wait_disturbance and stamp not in self.tau_d:
            silent.append(self.sub_disturbance.topic_name)
        if self.wait_tip and stamp not in self.tip:
            silent.append(self.sub_tip.topic_name)
        for topic in silent:
            nodes = [i.node_name for i in self.get_publishers_info_by_topic(topic)]
            who = ', '.join(nodes) if nodes else 'no publisher at all'
            self.get_logger().error(f'step {self.k} (t = {stamp * 1e-9:.3f} s): nothing on '
                                    f'{topic} for {waited:.1f} s (from: {who})')

    # --- realtime ----------------------------------------------------------------------
    def _realtime_tick(self):
        now = self.get_clock().now().nanoseconds
        if self._last_tick_ns is not None:
            # Integrate the time that really passed, bounded so a stall is not a jump.
            dt = min(now - self._last_tick_ns, 5 * self.period_ns) * 1e-9
            if not self._new_command:
                self.counters['late_commands'] += 1
            fresh = (self.command is not None and
                     now - self.command_stamp_ns <= self.command_timeout_ns)
            if self.command is not None and not fresh:
                self.counters['stale_commands'] += 1
            tau = self.command if fresh else np.zeros(2)
            self.sim.step(self._last_tick_ns * 1e-9, dt, tau, self.latest_tau_d,
                          self.latest_tip)
            self.tau_applied = tau
        self._last_tick_ns = now
        self._new_command = False
        self._publish_state(now)
        self._publish_truth(now, self.latest_tau_d, self.latest_tip)

    def _report_counters(self):
        self.get_logger().info('realtime: ' + ', '.join(f'{k} {v}'
                                                         for k, v in self.counters.items()))

    def _reject(self, err):
        self.counters['rejected_inputs'] += 1
        self.get_logger().warn(f'rejected input: {err}', throttle_duration_sec=1.0)


def main(args=None):
    """Entry point of ``ros2 run twolink_ros plant``."""
    return run(PlantNode, args)
