"""
``twolink run`` as a supervisor: signals, killed and stopped nodes, busy domains, bad input.

Each test starts the real command (``.venv/bin/twolink run``) in a session of its own,
as a shell would, finds its node processes among its children by PID, and checks what a
user would see: the exit code, one line on stderr, no process left behind, a bag that
is closed (metadata.yaml), and a report only for a run that completed on its own inputs.
"""

import dataclasses
import os
from pathlib import Path
import signal
import subprocess
import time

from graph_support import PAPER
import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from support import BIN, ROOT
from twolink_ros import procfs
from twolink_ros.analysis.bag_series import read_bag
from twolink_ros.bag.reader import messages
from twolink_ros.core.config import load_scenario
from twolink_ros.core.simulation import simulate
from twolink_ros.ros import topics

GRAPH = {'plant', 'controller', 'trajectory', 'disturbance', 'recorder'}
START_TIMEOUT = 90.0  # [s] until the graph steps, on a loaded machine
STOP_TIMEOUT = 45.0  # [s] SIGINT, SIGTERM and SIGKILL waits of every node, bounded


def _twolink(args, **kwargs):
    return subprocess.Popen([str(BIN / 'twolink'), *args], cwd=ROOT, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True, **kwargs)


def _children(pid):
    """Return {executable name: pid} of the children of ``pid``."""
    found = {}
    for child in procfs.children(pid):
        try:
            argv = Path(f'/proc/{child}/cmdline').read_bytes().decode().split('\0')
        except OSError:
            continue
        # A console script runs as `python <script> ...`.
        names = [Path(a).name for a in argv[:2]]
        found[next((n for n in names if n in GRAPH), names[0])] = child
    return found


_alive = procfs.running


def _wait_running(proc, logs: Path):
    """Wait until every node runs and the plant steps; return {name: pid}."""
    deadline = time.monotonic() + START_TIMEOUT
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        kids = _children(proc.pid)
        plant_log = logs / 'plant.log'
        if GRAPH <= set(kids) and plant_log.exists() and 't = ' in plant_log.read_text():
            return {n: kids[n] for n in GRAPH}
        time.sleep(0.1)
    proc.kill()
    raise AssertionError('the graph never ran:\n' + ''.join(proc.communicate()))


def _kill_all(pids):
    for pid in pids:
        if _alive(pid):
            os.kill(pid, signal.SIGKILL)


@pytest.fixture
def runs():
    """Collect started ``twolink run`` processes; any left is killed with its nodes."""
    started = []
    yield started
    for proc in started:
        kids = _children(proc.pid).values()
        if proc.poll() is None:
            proc.kill()
        _kill_all(kids)
        proc.communicate(timeout=10)


def _start_run(runs, tmp_path, name='bag', *extra, duration='600'):
    bag = tmp_path / name
    proc = _twolink(['run', str(PAPER), '--duration', duration, '--bag', str(bag), *extra])
    runs.append(proc)
    return proc, bag, tmp_path / f'{name}-logs'


@pytest.mark.parametrize('signals, code', [
    ((signal.SIGTERM,), 143),
    ((signal.SIGHUP,), 129),
    ((signal.SIGINT, signal.SIGINT), 130),   # Ctrl-C, and again 0.3 s later
])
def test_signal_stops_every_node_and_closes_the_bag(tmp_path, runs, signals, code):
    proc, bag, logs = _start_run(runs, tmp_path)
    pids = _wait_running(proc, logs)
    for sig in signals:
        proc.send_signal(sig)
        time.sleep(0.3)
    out, err = proc.communicate(timeout=STOP_TIMEOUT)
    assert proc.returncode == code, out + err
    assert not [n for n, pid in pids.items() if _alive(pid)], err
    assert (bag / 'metadata.yaml').is_file(), err
    assert not (tmp_path / 'bag-report').exists()
    assert 'Traceback' not in err


def test_sigkill_of_twolink_stops_every_node_and_the_bag_is_closed(tmp_path, runs):
    proc, bag, logs = _start_run(runs, tmp_path)
    pids = _wait_running(proc, logs)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=5)
    killed = time.monotonic()
    while any(_alive(p) for p in pids.values()) and time.monotonic() - killed < 20.0:
        time.sleep(0.05)
    # The nodes are asked to stop at once (PR_SET_PDEATHSIG); the recorder then closes
    # its bag, which takes longer than stopping a node.
    gone = time.monotonic() - killed
    assert not [n for n, p in pids.items() if _alive(p)], f'still alive after {gone:.1f} s'
    # Required: none outlives it by more than 2 s (measured here: 0.25 s); 1 s of margin
    # for a loaded machine.
    assert gone < 3.0, f'the last node ended {gone:.1f} s after twolink run'
    assert (bag / 'metadata.yaml').is_file()
    for name in ('plant', 'controller', 'trajectory', 'disturbance'):
        assert 'Traceback' not in (logs / f'{name}.log').read_text()


def test_stopped_and_killed_nodes_are_named(tmp_path, runs):
    proc, bag, logs = _start_run(runs, tmp_path)
    pids = _wait_running(proc, logs)
    os.kill(pids['controller'], signal.SIGSTOP)
    line = ''
    deadline = time.monotonic() + 20.0
    while 'is stopped' not in line and time.monotonic() < deadline:
        line = proc.stderr.readline()
    assert 'controller' in line and 'is stopped' in line, line
    os.kill(pids['controller'], signal.SIGKILL)
    out, err = proc.communicate(timeout=STOP_TIMEOUT)
    assert proc.returncode == 1, out + err
    assert 'controller' in err and 'killed by SIGKILL' in err, err
    assert 'no report' in err
    assert not [n for n, p in pids.items() if _alive(p)]
    assert (bag / 'metadata.yaml').is_file()


def _config_with_k2(tmp_path, name, k2):
    text = PAPER.read_text()
    assert text.count('k2: 10.0') == 1
    path = tmp_path / f'{name}.yaml'
    path.write_text(text.replace('k2: 10.0', f'k2: {k2}'))
    return path


def test_busy_domain_refused_and_isolated_runs_equal_their_offline(tmp_path, runs):
    duration = 1.5
    first, _, logs_a = _start_run(runs, tmp_path, 'a')
    _wait_running(first, logs_a)
    # Same domain, nothing isolated: refused before any process starts.
    second = _twolink(['run', str(PAPER), '--duration', str(duration), '--bag',
                       str(tmp_path / 'b')])
    runs.append(second)
    out, err = second.communicate(timeout=60)
    assert second.returncode == 2, out + err
    # Discovery may not have seen every node yet; any one of them is named.
    assert 'another graph' in err and any(f'/{n}' in err for n in GRAPH), err
    assert len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / 'b-logs').exists()
    first.send_signal(signal.SIGINT)
    first.communicate(timeout=STOP_TIMEOUT)
    # Two isolated runs at once, with different gains: each equals its own offline run,
    # and each report sits beside its own bag.
    configs = {name: _config_with_k2(tmp_path, name, k2)
               for name, k2 in (('k2-10', 10.0), ('k2-40', 40.0))}
    pair = {}
    for name, config in configs.items():
        # One report is enough to show where it goes (each takes seconds to draw).
        report = [] if name == 'k2-10' else ['--no-report']
        pair[name] = _twolink(['run', str(config), '--duration', str(duration), '--bag',
                               str(tmp_path / f'iso-{name}'), '--isolated',
                               '--timeout', '240', *report])
        runs.append(pair[name])
    for name, proc in pair.items():
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, out + err
        assert 'isolated: ROS_DOMAIN_ID=' in err
    assert (tmp_path / 'iso-k2-10-report' / 'report.md').is_file()
    finals = []
    for name, config in configs.items():
        run = read_bag(tmp_path / f'iso-{name}')
        offline = simulate(dataclasses.replace(load_scenario(config), duration=duration))
        np.testing.assert_allclose(run.result.q, offline.q, rtol=0, atol=1e-9)
        finals.append(offline.q[-1])
        # The recorder had matched every publisher before the first step: the first
        # state was received as it was sent, not replayed from the history seconds
        # later (later ones may wait in its queue on a loaded machine).
        lags = [log_ns - (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)
                for _, log_ns, m in messages(tmp_path / f'iso-{name}', ['/joint_states'])]
        assert len(lags) == offline.t.size and abs(lags[0]) < 0.25e9, lags[:5]
    assert np.abs(finals[0] - finals[1]).max() > 1e-9  # the gains did differ


class _Rogue(Node):
    def __init__(self, context):
        super().__init__('rogue_controller', context=context)
        self.pub = self.create_publisher(Float64MultiArray, topics.COMMANDS,
                                         topics.LOCKSTEP_QOS)


def test_foreign_publisher_mid_run_stops_it_without_report(tmp_path, runs, rclpy_context):
    proc, bag, logs = _start_run(runs, tmp_path)
    pids = _wait_running(proc, logs)
    rogue = _Rogue(rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(rogue)
    deadline = time.monotonic() + STOP_TIMEOUT
    while proc.poll() is None and time.monotonic() < deadline:
        rogue.pub.publish(Float64MultiArray(data=[5.0, 5.0]))
        executor.spin_once(timeout_sec=0.01)
    out, err = proc.communicate(timeout=STOP_TIMEOUT)
    assert proc.returncode == 1, out + err
    assert 'controller/commands' in err, err
    assert 'no report' in err
    assert not (tmp_path / 'bag-report').exists()
    assert not [n for n, p in pids.items() if _alive(p)]


@pytest.mark.parametrize('args, field', [
    (['--duration', '-5'], 'plant.duration'),
    (['--duration', 'nan'], 'plant.duration'),
    (['--duration', 'inf'], 'plant.duration'),
    (['--bag', '/proc/twolink-bag'], '/proc'),
    (['--domain-id', '500'], '--domain-id'),
])
def test_bad_input_is_one_line_before_any_process(tmp_path, args, field):
    if '--bag' not in args:
        args += ['--bag', str(tmp_path / 'bag')]
    proc = subprocess.run([str(BIN / 'twolink'), 'run', str(PAPER), *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], proc.stderr
    assert not list(tmp_path.iterdir())


def test_bag_under_a_regular_file_is_one_line(tmp_path):
    (tmp_path / 'file').write_text('not a folder')
    proc = subprocess.run([str(BIN / 'twolink'), 'run', str(PAPER), '--bag',
                           str(tmp_path / 'file' / 'bag')], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert 'is not a folder' in proc.stderr
