"""The four-node graph over DDS in lockstep reproduces the offline simulation."""

import numpy as np

from graph_support import Collector, offline, overrides, PAPER, start_graph

DURATION = 0.4


def test_lockstep_graph_equals_offline_simulation(tmp_path, processes, rclpy_context):
    scenario, expected = offline(DURATION)
    steps = scenario.steps + 1
    extra = overrides(tmp_path, plant={'duration': DURATION})
    collector = Collector(rclpy_context, scenario.joints)
    procs = start_graph(processes, [PAPER, extra])
    ok = collector.spin_until(
        lambda: len(collector.states) >= steps and len(collector.commands) >= steps, 90.0)
    assert ok, (f'collected {len(collector.states)} states, {len(collector.commands)} '
                f'commands of {steps}; plant log:\n' + processes.stop(procs['plant']))
    assert procs['plant'].wait(timeout=30) == 0
    stamps = sorted(collector.states)
    assert stamps == [k * scenario.plant.period_ns for k in range(steps)]
    graph = np.array([collector.states[s] for s in stamps])
    np.testing.assert_allclose(graph[:, :2], expected.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(graph[:, 2:], expected.v, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.array(collector.commands[:steps]), expected.tau,
                               rtol=0, atol=1e-9)
