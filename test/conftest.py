"""
Test-session isolation for DDS: a private domain, localhost-only discovery.

Set at import, before any rclpy.init, so in-process nodes and every child process
started by the tests inherit it.
"""

import gc
import os
import secrets

import pytest

# Domain IDs above 101 keep Fast DDS ports clear of the ephemeral range on Linux;
# a random pick per session keeps parallel sessions on one machine apart.
os.environ['ROS_DOMAIN_ID'] = str(os.environ.get('TWOLINK_TEST_DOMAIN_ID')
                                  or 102 + secrets.randbelow(130))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
os.environ.setdefault('MPLBACKEND', 'Agg')


@pytest.fixture
def processes():
    """Start child processes with ``processes.start(cmd)``; all are stopped by PID after."""
    from support import ProcessGroup
    group = ProcessGroup()
    try:
        yield group
    finally:
        group.stop_all()


@pytest.fixture
def rclpy_context():
    """Give an initialised rclpy context for in-process test nodes, shut down afterwards."""
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)
        # A shut-down context keeps its DDS participant, and every reader of the test's
        # nodes, until the nodes and the context are freed; the nodes sit in reference
        # cycles (executors, callbacks). Left alone, the next test's plant counts them
        # as subscribers and may start before that test's own reader has matched.
        gc.collect()
        context.destroy()
