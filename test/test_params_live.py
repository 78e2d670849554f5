"""Live changes on a running controller: bad gains and safeties refused, good ones applied."""

import re
import time

from diagnostic_msgs.msg import DiagnosticArray
from graph_support import Collector, overrides, PAPER, start_graph
import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from std_srvs.srv import Trigger
from support import answer, ROOT, spin_until
from test_recorder import start_recorder, StatusListener

from twolink_ros.bag.parameters import bag_parameters
from twolink_ros.core import topics
from twolink_ros.core.builders import validate_node
from twolink_ros.core.errors import ConfigError
from twolink_ros.core.params import CONTROLLER
from twolink_ros.core.safety import SafetyConfig
from twolink_ros.core.topics import RECORDED_PARAMETERS
from twolink_ros.core.validate import bounds_of
from twolink_ros.ros import profiles

DURATION = 3.0
REAL_ARM = ROOT / 'config' / 'real_arm.yaml'


def _call(node, ask):
    return node.answer(ask)


def test_bad_gains_refused_good_gains_applied(tmp_path, processes, rclpy_context):
    # The plant waits for a call of ~/start: its run (3 s of sim time, about 1 s here) must
    # not be over before the test has asked it what it asks below.
    extra = overrides(tmp_path, plant={'duration': DURATION, 'wait_for_subscribers': 3,
                                       'autostart': False})
    node = Collector(rclpy_context, ('joint1', 'joint2'))
    recorder = start_recorder(processes, tmp_path / 'bag')
    procs = start_graph(processes, [PAPER, extra])
    client = AsyncParameterClient(node, 'controller')
    plant = AsyncParameterClient(node, 'plant')
    assert node.spin_until(lambda: client.services_are_ready(), 30.0)
    assert node.spin_until(lambda: plant.services_are_ready(), 30.0)

    # use_sim_time cannot change under a running node: refused, with the reason.
    for who in (client, plant):
        result = _call(node, lambda: who.set_parameters([Parameter('use_sim_time', value=False)]))
        assert not result.results[0].successful
        assert 'use_sim_time is fixed while the node runs' in result.results[0].reason
        value = _call(node, lambda: who.get_parameters(['use_sim_time'])).values[0]
        assert value.bool_value is True

    # The controller's parameters are in the bag before they change (the recorder says so).
    StatusListener(rclpy_context).wait_for(
        lambda s: '/controller' in s.get(RECORDED_PARAMETERS, '').split(','))
    start = node.create_client(Trigger, 'plant/start')
    assert node.spin_until(start.service_is_ready, 30.0)
    assert _call(node, lambda: start.call_async(Trigger.Request())).success
    assert node.spin_until(lambda: len(node.states) > 10, 30.0), 'graph did not start'

    bad = [(Parameter('absmc.k2', value=-1.0), 'absmc.k2'),
           (Parameter('absmc.k1', value=[50.0, float('nan')]), 'absmc.k1[1]'),
           (Parameter('absmc.h', value=[0.0, 3.0]), 'absmc.h[0]'),
           # M of eq. (56) is indefinite when k1 h + h lam < 1/4
           (Parameter('absmc.h', value=[0.001, 0.001]), 'eq. (56)'),
           (Parameter('absmc.k1', value=[50.0]), 'absmc.k1'),
           # gains that saturate every command (stability.check_known_gains)
           (Parameter('absmc.k2', value=1e-300), 'certainly unstable'),
           (Parameter('absmc.phi_hat_limit', value=1e308), 'exceeds torque_limit')]
    for param, reason in bad:
        result = _call(node, lambda: client.set_parameters([param])).results[0]
        assert not result.successful, param.name
        assert reason in result.reason, result.reason
    values = _call(node, lambda: client.get_parameters(['absmc.k2', 'absmc.lam'])).values
    assert list(values[0].double_array_value) == [10.0]
    assert list(values[1].double_array_value) == [5.0, 5.0]

    result = _call(node, lambda: client.set_parameters(
        [Parameter('absmc.k2', value=20.0)])).results[0]
    assert result.successful, result.reason
    value = _call(node, lambda: client.get_parameters(['absmc.k2'])).values[0]
    # One number for a per-joint k2 is every joint's.
    assert value.type == ParameterType.PARAMETER_DOUBLE_ARRAY
    assert list(value.double_array_value) == [20.0]

    # The controller kept answering every step: the run completes.
    deadline = time.monotonic() + 60
    while procs['plant'].poll() is None and time.monotonic() < deadline:
        node.spin_until(lambda: False, 0.2)
    assert procs['plant'].poll() == 0
    assert len(node.states) == int(DURATION * 1000) + 1
    log = processes.stop(procs['controller'])
    assert 'new gains' in log and 'k2=(20.0, 20.0)' in log
    assert 'refused use_sim_time := False' in log
    # The bag says what ran: the gains at the start and the one change that was taken.
    processes.stop(recorder)
    recorded = bag_parameters(tmp_path / 'bag')
    assert recorded.node('controller')['absmc.k2'] == [10.0]
    assert recorded.node('controller')['type'] == 'absmc'
    assert [(node, name, value) for _, node, name, value in recorded.changes] == [
        ('/controller', 'absmc.k2', [20.0])]


# --- safety parameters: bounded, and every live change said ---------------------------

def test_safety_parameters_have_upper_bounds_that_keep_them_safeties():
    """A watchdog switched off (1e9 s), a ramp that is a step: refused, naming the bound."""
    for spec in (s for s in CONTROLLER if s.name.startswith('safety.') and not s.choices):
        field = spec.name[len('safety.'):]
        bounds = bounds_of(SafetyConfig, field)
        assert bounds.maximum is not None and bounds.why, field
        value = type(bounds.maximum)(bounds.maximum * 10)
        with pytest.raises(ConfigError, match=rf'^{field}: must be .*<= {bounds.maximum:g} '
                                              rf'\(beyond it {re.escape(bounds.why)}\), got'):
            SafetyConfig(**{field: value})
        with pytest.raises(ConfigError, match=rf'controller\.safety\.{field}: must be'):
            validate_node('controller', {f'safety.{field}': value})
        assert spec.maximum == bounds.maximum and bounds.why in spec.description
        SafetyConfig(**{field: bounds.maximum})  # the bound itself is accepted


def test_live_safety_changes_are_bounded_logged_and_on_diagnostics(processes, rclpy_context):
    """ros2 param set of a safety: out of bounds refused; in bounds a WARN and /diagnostics."""
    proc = processes.start(['controller', '--ros-args', '--params-file', str(REAL_ARM),
                            '-r', '__ns:=/live_safety'])
    node = Node('live_safety_probe', context=rclpy_context)
    statuses = []
    node.create_subscription(
        DiagnosticArray, topics.DIAGNOSTICS,
        lambda m: statuses.extend(s for s in m.status
                                  if s.name.startswith('/live_safety/controller')),
        profiles.MONITOR_QOS)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    client = AsyncParameterClient(node, '/live_safety/controller')
    assert spin_until(executor, client.services_are_ready, 30.0), processes.stop(proc)

    def set_one(name, value):
        return answer(executor, lambda: client.set_parameters(
            [Parameter(name, value=value)])).results[0]

    for name, value in (('safety.state_timeout', 1e9), ('safety.state_timeout', 50.0),
                        ('safety.max_torque_step', 1e9)):
        assert not set_one(name, value).successful, (name, value)
    assert spin_until(executor, lambda: statuses, 5.0)
    assert all(s.message != 'safety parameter changed live' for s in statuses)
    result = set_one('safety.state_timeout', 0.5)
    assert result.successful, result.reason

    def said():
        values = [{kv.key: kv.value for kv in s.values} for s in statuses
                  if s.message == 'safety parameter changed live']
        return [v for v in values
                if v['last safety change'] == 'safety.state_timeout 0.05 -> 0.5']
    assert spin_until(executor, said, 5.0), [s.message for s in statuses]
    assert said()[0]['safety_changes'] == '1'
    log = processes.stop(proc)
    assert '[WARN]' in log and 'safety parameter changed live: safety.state_timeout 0.05 ' \
        '-> 0.5' in log, log
