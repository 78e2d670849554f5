"""
The controller drives a stand-in arm driver by configuration and remapping alone.

Real processes over DDS: ``controller`` with config/real_arm.yaml (plus one override,
``command_format: joint_state``, which the stand-in takes) and remaps only, the
trajectory node in realtime mode with the same file, and test/driver_standin.py, whose
namespace, topic names, joint order (reversed, plus a gripper) and command format are
its own. The control period is the stand-in's, 1 / 250 Hz = 4 ms: the controller
computes on every joint_states message.

Bounds (generous, for a loaded 2-core machine; ``-s`` prints the measured values):

- tracking, from 4 s after the first command (5 s after the stream comes back) on:
  per joint, median |q - q_d(stamp)| < 0.02 rad, 75th percentile < 0.05 rad, max < 1.0
  rad, twice the amplitude (an uncontrolled arm is off by about 0.5 most of the time). The
  same loop offline (core objects, 200 Hz hold, one period of command latency, the
  reference one period old) gives max 0.0031 / 0.0041 rad. The graph measured, on a
  lightly loaded machine, median 0.0006-0.002 and max 0.0016-0.012 rad; with other
  graphs and benchmarks loading both cores (load 9-15) medians of 0.003-0.011, 90th
  percentiles up to 0.1 and maxima up to 0.23 rad (0.71 once without raised priority):
  a 50-190 ms stall of a process is answered by the watchdog with zero torque, and the
  recovery saturates. The loop's processes run at nice -10 (``realtime_priority``).
- watchdog: the first safe command is stamped no earlier than ``state_timeout`` and no
  later than ``state_timeout + watchdog period + 0.25 s`` after the last joint_states
  stamp; the watchdog period is min(state_timeout, reference_timeout) / 4 = 12.5 ms,
  so the bound is 62.5 ms + 250 ms of scheduling slack (62.5 periods). Measured: 61-65
  ms (12.3-13.1 periods). The safe command then repeats at the watchdog period until
  the stream comes back.
"""

import math
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import driver_standin as standin
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from support import BIN, ProcessGroup, ROOT, spin_until
from twolink_ros.core.config import read_params_file
from twolink_ros.core.controllers import URDF_EFFORT_LIMITS
from twolink_ros.core.params import (CONTROLLER, controller_from_params, reference_from_params,
                                     safety_from_params, TRAJECTORY, with_defaults)
from twolink_ros.ros import conversions as conv
from twolink_ros.ros import topics
import yaml

REAL_ARM = ROOT / 'config' / 'real_arm.yaml'
RATE = 200.0                  # stand-in driver [Hz]: the control rate
PERIOD = 1.0 / RATE
STATE_TOPIC = f'{standin.NAMESPACE}/{standin.STATE_TOPIC}'
COMMAND_TOPIC = f'{standin.NAMESPACE}/{standin.COMMAND_TOPIC}'
PAUSE_TOPIC = f'{standin.NAMESPACE}/{standin.PAUSE_TOPIC}'
CONVERGE = 4.0                # [s] after the first command before tracking is measured
WINDOW = 4.0                  # [s] of tracking measured
TRACK_BOUND = {'median': 0.02, 'p75': 0.05, 'max': 1.0}  # [rad], per joint; max: bounded
PAUSE = 1.5                   # [s] the joint_states stream is cut (>= 1 diagnostics period)
SLACK = 0.25                  # [s] scheduling slack of the watchdog bound
START_TIMEOUT = 60.0          # [s] for every process to start and the loop to close
NICE = -10                    # priority of the loop's processes (see realtime_priority)
# The monitor keeps 10 s of states and commands, should the test process itself stall.
DEEP = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)


def params():
    """Read the controller and trajectory parameters of config/real_arm.yaml (schema)."""
    nodes = read_params_file(REAL_ARM)
    ctrl = with_defaults(CONTROLLER, nodes['controller'], 'controller')
    traj = with_defaults(TRAJECTORY, nodes['trajectory'], 'trajectory')
    return ctrl, traj


CTRL, TRAJ = params()
JOINTS = tuple(CTRL['joints'])
CONFIG = controller_from_params(CTRL)
SAFETY = safety_from_params(CTRL)
LIMIT = np.asarray(CONFIG.torque_limit)
REFERENCE = reference_from_params(TRAJ)
WATCHDOG = min(SAFETY.state_timeout, SAFETY.reference_timeout) / 4.0


class ArmMonitor(Node):
    """Records the stand-in's joint_states, the controller's commands and /diagnostics."""

    def __init__(self, context):
        super().__init__('real_arm_monitor', context=context)
        self.states = []       # (stamp ns, q (2,) in the order of JOINTS)
        self.commands = []     # (stamp ns, tau (2,) in the order of JOINTS)
        self.diagnostics = []  # (monotonic receive time, DiagnosticStatus of the controller)
        self.create_subscription(JointState, STATE_TOPIC, self._on_state, DEEP)
        self.create_subscription(JointState, COMMAND_TOPIC, self._on_command, DEEP)
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics,
                                 topics.MONITOR_QOS)
        self.pub_pause = self.create_publisher(Bool, PAUSE_TOPIC, standin.PAUSE_QOS)
        self.pub_state = self.create_publisher(JointState, STATE_TOPIC, topics.REALTIME_QOS)
        self.spinner = SingleThreadedExecutor(context=context)
        self.spinner.add_node(self)

    def _on_state(self, msg):
        try:
            js = conv.read_joint_state(msg, JOINTS, ('position',))
        except ValueError:
            return  # the malformed ones this test sends itself
        self.states.append((conv.from_time(msg.header.stamp), js['position']))

    def _on_command(self, msg):
        tau = conv.read_joint_state(msg, JOINTS, ('effort',), 'command')['effort']
        self.commands.append((conv.from_time(msg.header.stamp), tau))

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if status.name.startswith('controller'):
                self.diagnostics.append((time.monotonic(), status))

    def spin_for(self, seconds):
        """Spin for ``seconds`` s."""
        spin_until(self.spinner, lambda: False, seconds)

    def spin_until(self, predicate, timeout):
        """Spin until ``predicate()`` or ``timeout`` s; return whether it held."""
        return spin_until(self.spinner, predicate, timeout)

    def errors(self, start_ns, end_ns):
        """|q - q_d(stamp)| (N, 2) of the states stamped in [start_ns, end_ns)."""
        rows = [np.abs(q - REFERENCE.sample(s * 1e-9).q) for s, q in self.states
                if start_ns <= s < end_ns]
        return np.array(rows).reshape(-1, 2)


def drain(proc, lines):
    """Read ``proc``'s output in a thread so a full pipe never blocks it."""
    thread = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    thread.start()
    return thread


def realtime_priority(cmd):
    """
    Run ``cmd`` (a venv console script or ``python``) under ``nice -n NICE``.

    A real arm's control processes run at raised priority; here it keeps the loop at
    its rate while other work loads both cores. Without the permission (not root)
    ``nice`` says so and runs the command at normal priority.
    """
    return ['nice', '-n', str(NICE), str(BIN / cmd[0]), *cmd[1:]]


def log_tail(logs, n=30):
    """Join the last ``n`` lines of each process's output, for failure messages."""
    return '\n'.join(f'--- {name}\n' + ''.join(lines[-n:]) for name, lines in logs.items())


def joint_state_commands(folder):
    """Write the params file that has the controller command JointState, as the stand-in takes."""
    override = folder / 'joint_state_format.yaml'
    override.write_text(yaml.safe_dump(
        {'/**/controller': {'ros__parameters': {'command_format': 'joint_state'}}}))
    return override


# The stand-in driver at the loop's rate.
STANDIN = ['python', str(ROOT / 'test' / 'driver_standin.py'), '--ros-args',
           '-p', f'rate:={RATE}']


def close_loop(monitor, group, commands: dict, logs: dict) -> None:
    """Start ``commands`` at the loop's priority, output into ``logs``; wait for the loop."""
    for name, cmd in commands.items():
        logs[name] = []
        drain(group.start(realtime_priority(cmd)), logs[name])
    ok = monitor.spin_until(lambda: len(monitor.commands) > RATE, START_TIMEOUT)
    assert ok, 'the loop did not close\n' + log_tail(logs)


@pytest.fixture(scope='module')
def arm(realtime_exclusive, tmp_path_factory):
    """Stand-in driver, trajectory and controller running; the loop closed."""
    override = joint_state_commands(tmp_path_factory.mktemp('real_arm'))
    group = ProcessGroup()
    context = rclpy.Context()
    rclpy.init(context=context)
    logs = {}
    try:
        monitor = ArmMonitor(context)
        close_loop(monitor, group, {
            'driver': STANDIN,
            'trajectory': ['trajectory', '--ros-args', '--params-file', str(REAL_ARM)],
            'controller': ['controller', '--ros-args', '--params-file', str(REAL_ARM),
                           '--params-file', str(override),
                           '-r', f'joint_states:={STATE_TOPIC}',
                           '-r', f'/controller/commands:={COMMAND_TOPIC}'],
        }, logs)
        monitor.logs = logs
        monitor.group = group
        monitor.first_command_ns = monitor.commands[0][0]
        yield monitor
    finally:
        group.stop_all()
        rclpy.try_shutdown(context=context)


def test_real_arm_yaml_matches_the_schema():
    """Every name in config/real_arm.yaml is a parameter; values pass validation."""
    raw = read_params_file(REAL_ARM)
    assert all(raw[node]['use_sim_time'] is False for node in ('controller', 'trajectory'))
    assert CTRL['mode'] == TRAJ['mode'] == 'realtime'
    assert CTRL['gravity_compensation'] is False
    assert SAFETY.safe_mode == 'damping'
    assert np.all(LIMIT <= URDF_EFFORT_LIMITS)
    assert CONFIG.absmc.phi_hat_limit == 0.5


def check_tracking(err, when, logs):
    """Assert the TRACK_BOUND statistics of ``err`` (N, 2) [rad], printing them."""
    stats = {'median': np.median(err, axis=0), 'p75': np.percentile(err, 75, axis=0),
             'p90': np.percentile(err, 90, axis=0),
             'rms': np.sqrt((err ** 2).mean(axis=0)), 'max': err.max(axis=0)}
    print(f'\ntracking {when}, {len(err)} states: ' + ', '.join(
        f'{k} {np.array2string(v, precision=4)}' for k, v in stats.items()) + ' rad')
    for key, bound in TRACK_BOUND.items():
        assert np.all(stats[key] < bound), f'{key} {stats[key]} >= {bound}\n' + log_tail(logs)


def test_tracks_the_standin_arm(arm):
    """After CONVERGE s the stand-in arm follows q_d within TRACK_BOUND; commands bounded."""
    start = arm.first_command_ns + int(CONVERGE * 1e9)
    end = start + int(WINDOW * 1e9)
    ok = arm.spin_until(lambda: arm.states and arm.states[-1][0] >= end, CONVERGE + WINDOW + 30)
    assert ok, log_tail(arm.logs)
    err = arm.errors(start, end)
    assert len(err) > 0.5 * WINDOW * RATE, f'only {len(err)} states in {WINDOW} s'
    check_tracking(err, f'after {CONVERGE:g} s', arm.logs)
    taus = np.array([tau for _, tau in arm.commands])
    assert np.all(np.isfinite(taus)) and np.all(np.abs(taus) <= LIMIT)


def _pause_gap(arm, after_ns):
    """Return the stamps of the last state before the cut and the first after it."""
    stamps = np.array([s for s, _ in arm.states if s >= after_ns])
    i = int(np.argmax(np.diff(stamps)))
    return int(stamps[i]), int(stamps[i + 1])


def test_state_stream_cut_gives_safe_command_then_tracking_resumes(arm):
    """Cut joint_states for PAUSE s: safe (zero) command within the bound; tracking resumes."""
    assert arm.spin_until(lambda: arm.pub_pause.get_subscription_count() > 0, 10.0)
    cut_ns = arm.states[-1][0]
    arm.pub_pause.publish(Bool(data=True))
    arm.spin_for(PAUSE)
    arm.pub_pause.publish(Bool(data=False))
    ok = arm.spin_until(lambda: arm.states[-1][0] > cut_ns + int((PAUSE + 0.5) * 1e9), 30.0)
    assert ok, 'the stream did not come back\n' + log_tail(arm.logs)
    last, back = _pause_gap(arm, cut_ns)
    assert (back - last) * 1e-9 > 0.5 * PAUSE, (last, back)
    state_stamps = {s for s, _ in arm.states}
    safe = [(s, tau) for s, tau in arm.commands
            if last < s < back and s not in state_stamps]
    assert safe, 'no safe command while joint_states was cut\n' + log_tail(arm.logs)
    reaction = (safe[0][0] - last) * 1e-9
    gaps = np.diff([s for s, _ in safe]) * 1e-9
    bound = SAFETY.state_timeout + WATCHDOG + SLACK
    print(f'\nwatchdog: first safe command {reaction * 1e3:.1f} ms = '
          f'{reaction / PERIOD:.1f} periods after the last state (bound {bound * 1e3:.1f} ms'
          f' = {bound / PERIOD:.1f} periods); {len(safe)} safe commands over '
          f'{(back - last) * 1e-9:.2f} s, largest gap {gaps.max(initial=0) * 1e3:.1f} ms')
    assert SAFETY.state_timeout - 0.002 <= reaction <= bound, reaction
    # damping from a stale velocity is no damping: zero (the driver holds gravity)
    assert all(np.all(tau == 0.0) for _, tau in safe), safe[:3]
    assert (back - safe[-1][0]) * 1e-9 <= WATCHDOG + SLACK, 'the safe command stopped'
    assert gaps.max(initial=0) <= WATCHDOG + SLACK

    # Control resumes on the first fresh state, and tracking with it.
    resumed = [s for s, _ in arm.commands if s >= back and s in state_stamps]
    assert resumed and (resumed[0] - back) * 1e-9 < 1.0
    start = back + int((CONVERGE + 1.0) * 1e9)
    end = start + int(2.0 * 1e9)
    assert arm.spin_until(lambda: arm.states[-1][0] >= end, CONVERGE + 30.0)
    err = arm.errors(start, end)
    # A starved driver publishes late, not never: a quarter of the nominal rate suffices.
    assert len(err) > 0.5 * RATE, f'only {len(err)} states in 2 s'
    check_tracking(err, f'{CONVERGE + 1.0:g} s after the stream came back', arm.logs)

    # Diagnostics said so, with the counters.
    rx_cut = [t for t, st in arm.diagnostics if st.message == 'joint_states stale']
    assert rx_cut, [st.message for _, st in arm.diagnostics]
    stale = [st for _, st in arm.diagnostics if st.message == 'joint_states stale']
    assert all(st.level == DiagnosticStatus.ERROR for st in stale)
    assert arm.spin_until(lambda: arm.diagnostics[-1][0] > rx_cut[-1] + 1.5, 10.0)
    values = {kv.key: kv.value for kv in arm.diagnostics[-1][1].values}
    assert int(values['stale_events']) >= 1 and int(values['safe_commands']) >= len(safe)


def test_diagnostics_show_state_counters_and_error(arm):
    """
    OK while tracking, saturating (start-up), a rejected input named; counters, e1.

    A status names the worst of the last second (stale > saturating > rejected > OK), so
    the malformed joint states are sent until a second without saturation shows them.
    """
    def seen(message, since=0.0):
        return any(st.message == message for t, st in arm.diagnostics if t > since)

    assert arm.spin_until(lambda: seen('tracking'), 30.0), 'no quiet second'
    assert seen('saturating')
    bad = conv.joint_state(time.time_ns(), standin.JOINTS, (math.nan, 0.0), (0.0, 0.0))
    assert arm.spin_until(lambda: arm.pub_state.get_subscription_count() > 0, 10.0)
    sent = time.monotonic()
    while not seen('rejected input', sent) and time.monotonic() < sent + 30.0:
        arm.pub_state.publish(bad)  # on the driver's topic: rejected, counted, named
        arm.spin_for(0.2)
    assert seen('rejected input', sent), [st.message for t, st in arm.diagnostics if t > sent]
    print('\ndiagnostics messages:', sorted({st.message for _, st in arm.diagnostics}))
    levels = {'tracking': DiagnosticStatus.OK, 'saturating': DiagnosticStatus.WARN,
              'rejected input': DiagnosticStatus.WARN,
              'joint_states stale': DiagnosticStatus.ERROR,
              'reference stale': DiagnosticStatus.ERROR}
    for _, st in arm.diagnostics:
        assert st.level == levels[st.message], (st.message, st.level)
    values = {kv.key: kv.value for kv in arm.diagnostics[-1][1].values}
    for key in ('steps', 'rejected_inputs', 'saturated_steps', 'safe_commands',
                'stale_events', 'last rejected input'):
        assert key in values, key
    assert int(values['rejected_inputs']) >= 1 and 'non-finite' in values['last rejected input']
    assert int(values['saturated_steps']) >= 1 and int(values['steps']) > 2 * RATE
    tracking = [{kv.key: float(kv.value) for kv in st.values if 'e1|' in kv.key}
                for _, st in arm.diagnostics if st.message == 'tracking']
    for joint in JOINTS:
        assert all(v[f'{joint} |e1| [rad]'] >= 0.0 for v in tracking)
        # the error of the quietest second, as the test measures it
        quiet = min(v[f'{joint} max |e1| last 1 s [rad]'] for v in tracking)
        assert quiet < TRACK_BOUND['median'], quiet


REMAPS = [  # (namespace, remap rule, command topic it gives); each in its own namespace
    ('/ns_a', '~/commands:=/remap_a', '/remap_a'),
    ('/ns_b', '/ns_b/controller/commands:=/remap_b', '/remap_b'),
    ('/ns_c', 'controller/commands:=/remap_c', '/remap_c'),
    ('/ns_d', '/controller/commands:=/remap_d', '/ns_d/controller/commands'),  # no match
    ('/ns_e', 'commands:=/remap_e', '/ns_e/controller/commands'),  # /ns_e/commands: none
]


def test_remapping_the_private_command_topic(processes, rclpy_context):
    """
    Which ``-r`` rules move ``~/commands``: ``~/``, or the name expanded in the namespace.

    The root-namespace form ``/controller/commands:=...`` is the one the ``arm`` fixture
    uses; in a shell, quote ``'~/commands:=...'`` (an unquoted ``~/`` is the home dir).
    """
    node = Node('remap_probe', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    for ns, rule, _ in REMAPS:
        processes.start(['controller', '--ros-args', '--params-file', str(REAL_ARM),
                         '-r', f'__ns:={ns}', '-r', rule])

    def topics_of(ns):
        try:
            found = node.get_publisher_names_and_types_by_node('controller', ns)
        except Exception:  # the node is not discovered yet
            return None
        return {name for name, _ in found}

    def all_found():
        return all(expected in (topics_of(ns) or ()) for ns, _, expected in REMAPS)

    spin_until(executor, all_found, START_TIMEOUT)
    for ns, rule, expected in REMAPS:
        names = topics_of(ns) or set()
        assert expected in names, (ns, rule, sorted(names))
        target = rule.split(':=')[1]
        assert (target in names) == (target == expected), (ns, rule, sorted(names))
