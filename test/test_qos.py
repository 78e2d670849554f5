"""
The controller's QoS meets the publishers people have (issue 11, item 2).

Real time: joint_states and the reference are subscribed best-effort
(``topics.REALTIME_INPUT_QOS``): a best-effort reader takes reliable and best-effort
writers alike, so a driver publishing sensor-data QoS is controlled as one publishing
reliable. The ROS convention overrides it: ``qos_overrides.<topic>.subscription.
reliability`` (and ``depth``, ``history``) in the params file; a bad value is one line,
exit 2. Each is a real controller process and rclpy publishers of each kind over DDS.
"""

import time

import pytest
from rclpy.qos import qos_profile_sensor_data, ReliabilityPolicy
from support import spin_until
from test_reacquire import Feeder, remaps
from test_real_arm import REAL_ARM
from twolink_ros.ros import topics
import yaml

START_TIMEOUT = 60.0
FEED = 1.5   # [s] of joint states and reference at 200 Hz


def start_controller(processes, prefix, *params_files):
    """Start a realtime controller (config/real_arm.yaml) on the topics under ``prefix``."""
    files = [a for f in params_files for a in ('--params-file', str(f))]
    return processes.start(['controller', '--ros-args', '--params-file', str(REAL_ARM),
                            *files, *remaps(prefix)])


def controller_reader(node, topic):
    """Return the QoS profile of the controller's subscription to ``topic``, or None."""
    found = [i.qos_profile for i in node.get_subscriptions_info_by_topic(topic)
             if i.node_name == 'controller']
    return found[0] if found else None


def feeds(feeder, seconds=FEED):
    """Feed ``seconds`` s of input; return how many commands the law computed meanwhile."""
    start = time.monotonic()
    feeder.feed(seconds)
    feeder.spin_until(lambda: False, 0.2)
    return len(feeder.computed(start))


def test_realtime_inputs_take_reliable_and_best_effort_publishers(processes, rclpy_context):
    """A reliable driver and a sensor-data (best-effort) driver both get commands."""
    proc = start_controller(processes, '/qos_a')
    reliable = Feeder(rclpy_context, '/qos_a', topics.REALTIME_QOS, 'reliable')
    assert reliable.spin_until(lambda: controller_reader(reliable, '/qos_a/joint_states'),
                               START_TIMEOUT), processes.stop(proc)
    assert feeds(reliable) > 0.2 * FEED * 200, processes.stop(proc)
    readers = {t: controller_reader(reliable, f'/qos_a/{t}').reliability
               for t in ('joint_states', 'reference')}
    reliable.destroy_node()
    best_effort = Feeder(rclpy_context, '/qos_a', qos_profile_sensor_data, 'best_effort')
    assert best_effort.spin_until(
        lambda: best_effort.pub_state.get_subscription_count() > 0
        and best_effort.pub_ref.get_subscription_count() > 0, 10.0), \
        'the best-effort publishers did not match the controller\n' + processes.stop(proc)
    assert feeds(best_effort) > 0.2 * FEED * 200, processes.stop(proc)
    assert proc.poll() is None
    assert readers == dict.fromkeys(readers, ReliabilityPolicy.BEST_EFFORT), readers


def test_qos_override_in_the_params_file_is_applied(processes, rclpy_context, tmp_path):
    """``qos_overrides./qos_b/joint_states.subscription.reliability: reliable`` is taken."""
    override = tmp_path / 'qos.yaml'
    override.write_text(yaml.safe_dump({'/**/controller': {'ros__parameters': {
        'qos_overrides': {'/qos_b/joint_states': {'subscription': {
            'reliability': 'reliable', 'depth': 3}}}}}}))
    proc = start_controller(processes, '/qos_b', override)
    feeder = Feeder(rclpy_context, '/qos_b', topics.REALTIME_QOS, 'override')
    assert feeder.spin_until(lambda: controller_reader(feeder, '/qos_b/joint_states'),
                             START_TIMEOUT), processes.stop(proc)
    reader = controller_reader(feeder, '/qos_b/joint_states')
    assert reader.reliability == ReliabilityPolicy.RELIABLE, processes.stop(proc)
    # the reference keeps the default (reliable before the issue: this test failed then)
    assert controller_reader(feeder, '/qos_b/reference').reliability == \
        ReliabilityPolicy.BEST_EFFORT
    assert feeds(feeder) > 0.2 * FEED * 200, processes.stop(proc)
    # now incompatible with a best-effort driver, as asked
    best_effort = Feeder(rclpy_context, '/qos_b', qos_profile_sensor_data, 'best_effort')
    spin_until(best_effort.executor_, lambda: False, 1.0)
    assert best_effort.pub_state.get_subscription_count() == 0
    assert proc.poll() is None


@pytest.mark.parametrize('policy, value', [('reliability', 'sometimes'), ('depth', -4),
                                           ('reliability', 3)])
def test_bad_qos_override_is_one_line_exit_2(processes, tmp_path, policy, value):
    """An unknown reliability, a depth below 1, a wrong type: one line, exit code 2."""
    override = tmp_path / 'qos.yaml'
    override.write_text(yaml.safe_dump({'/**/controller': {'ros__parameters': {
        'qos_overrides': {'/qos_c/joint_states': {'subscription': {policy: value}}}}}}))
    proc = start_controller(processes, '/qos_c', override)
    assert proc.wait(timeout=30) == 2
    out = proc.stdout.read()
    lines = [line for line in out.splitlines() if line.strip()]
    assert len(lines) == 1 and 'qos_overrides' in lines[0] and str(value) in lines[0], out
