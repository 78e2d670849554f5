"""The controller works through remapped topics and a namespace, configuration only."""

from graph_support import Collector, offline, overrides, PAPER, start_graph
import numpy as np

DURATION = 0.3


def test_controller_in_namespace_with_remapped_topics(tmp_path, processes, rclpy_context):
    """Controller in /arm, state on /robot/measured, reference on /robot/desired."""
    scenario, expected = offline(DURATION)
    steps = scenario.steps + 1
    extra = overrides(tmp_path, plant={'duration': DURATION, 'wait_for_subscribers': 2})
    remaps = {
        'controller': ['-r', '__ns:=/arm', '-r', 'joint_states:=/robot/measured',
                       '-r', 'reference:=/robot/desired'],
        'plant': ['-r', 'joint_states:=/robot/measured',
                  '-r', 'controller/commands:=/arm/controller/commands'],
        'trajectory': ['-r', 'reference:=/robot/desired'],
    }
    collector = Collector(rclpy_context, scenario.joints, js_topic='/robot/measured',
                          cmd_topic='/arm/controller/commands')
    procs = start_graph(processes, [PAPER, extra], remaps)
    ok = collector.spin_until(
        lambda: len(collector.states) >= steps and len(collector.commands) >= steps, 90.0)
    assert ok, processes.stop(procs['plant']) + processes.stop(procs['controller'])
    graph = np.array([collector.states[s] for s in sorted(collector.states)])
    np.testing.assert_allclose(graph[:, :2], expected.q, rtol=0, atol=1e-9)
    assert np.abs(graph[:, :2] - expected.q_d).max() < 0.02  # it tracks
