"""
The player node over DDS: order, counts, bytes, rate, filter, offset, loop, clock.

The test writes a small bag with rosbags, plays it with ``.venv/bin/player`` or
``twolink play`` (child processes, topics remapped so that players run side by side)
and subscribes raw in this process. Timing checks are loose on purpose: a player can
be late on a loaded machine but never early, so "rate 0.5 takes at least twice as long
as rate 2" holds with a wide margin (the ideal ratio is 4).
"""

import dataclasses
import signal
import subprocess

import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from support import BIN, ROOT, spin_until
from twolink_ros.bag.qos import to_bag
from twolink_ros.bag.reader import bag_info, messages, raw_messages
from twolink_ros.bag.writer import BagWriter
from twolink_ros.core import topics
from twolink_ros.core.simulation import simulate
from twolink_ros.formats.fields import from_time, NS
from twolink_ros.formats.params_file import load_scenario, read_params_files
from twolink_ros.ros import profiles
from twolink_ros.ros.conversions import to_time

T0 = 1_700_000_000_000_000_000  # [ns] bag start, any epoch time
STEP = 50_000_000  # [ns] spacing of /clock and /joint_states
N = 20  # messages on /clock and /joint_states; half as many on /extra
TIMEOUT = 30.0  # [s] start-up plus playback on a loaded machine
# Two graph topics as the lockstep graph publishes them (the topic table), one other.
QOS = {'/clock': profiles.qos_of(topics.CLOCK, 'lockstep'),
       '/joint_states': profiles.qos_of(topics.JOINT_STATES, 'lockstep'),
       '/extra': profiles.MONITOR_QOS}


def write_bag(path):
    """Write the test bag; return its payloads per topic, in recording order."""
    with BagWriter(path) as bag:
        conns = {name: bag.connection(name, msgtype, [to_bag(QOS[name])]) for name, msgtype
                 in (('/clock', topics.TYPES[topics.CLOCK]),
                     ('/joint_states', topics.TYPES[topics.JOINT_STATES]),
                     ('/extra', 'std_msgs/msg/String'))}
        for k in range(N):
            stamp = T0 + k * STEP
            sim = to_time(k * STEP)
            bag.write(conns['/clock'], stamp, serialize_message(Clock(clock=sim)))
            bag.write(conns['/joint_states'], stamp, serialize_message(
                JointState(name=['joint1'], position=[float(k)])))
            if k % 2:
                bag.write(conns['/extra'], stamp + STEP // 2,
                          serialize_message(String(data=str(k))))
    recorded = {}
    for topic, _, stamp, data in raw_messages(path):
        recorded.setdefault(topic, []).append((stamp, data))
    return recorded


class Listener:
    """Raw subscriptions to ``prefix``/{clock, joint_states, extra}; DDS receive times."""

    def __init__(self, context, prefixes):
        self.node = Node('test_listener', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.got = {}
        types = {'/clock': Clock, '/joint_states': JointState, '/extra': String}
        for prefix in prefixes:
            for name, cls in types.items():
                topic = prefix + name
                self.got[topic] = []
                self.node.create_subscription(
                    cls, topic, lambda data, info, topic=topic: self.got[topic].append(
                        (info['received_timestamp'], data)), QOS[name], raw=True)

    def payloads(self, topic):
        return [data for _, data in self.got[topic]]

    def span(self, topic) -> float:
        """Return the seconds between the first and the last message received."""
        stamps = [t for t, _ in self.got[topic]]
        return (stamps[-1] - stamps[0]) / 1e9

    def spin_until(self, predicate, timeout=TIMEOUT) -> bool:
        return spin_until(self.executor, predicate, timeout)


def remaps(prefix):
    return [f'{name}:={prefix}{name}' for name in QOS]


def test_rate_order_bytes_and_clock(tmp_path, processes, rclpy_context):
    bag = tmp_path / 'bag'
    recorded = write_bag(bag)
    listener = Listener(rclpy_context, ['/fast', '/slow'])
    # The CLI and the node, side by side on remapped topics.
    fast = processes.start(['twolink', 'play', str(bag), '--rate', '2',
                            '--wait-for-subscribers', str(TIMEOUT),
                            '--remap', *remaps('/fast')])
    slow_args = ['player', '--ros-args', '-p', f'bag:={bag}', '-p', 'rate:=0.5',
                 '-p', f'wait_for_subscribers:={TIMEOUT}']
    for rule in remaps('/slow'):
        slow_args += ['-r', rule]
    slow = processes.start(slow_args)
    total = sum(len(v) for v in recorded.values())
    done = listener.spin_until(lambda: sum(map(len, listener.got.values())) >= 2 * total)
    outputs = {name: processes.stop(proc) if not done else proc.communicate(timeout=TIMEOUT)[0]
               for name, proc in (('fast', fast), ('slow', slow))}
    assert done, {t: len(v) for t, v in listener.got.items()}
    assert fast.returncode == 0 and slow.returncode == 0, outputs  # exits at the end
    for prefix in ('/fast', '/slow'):
        for name, in_bag in recorded.items():
            # The bag's bytes as they are, in order, every message once (DDS may pad the
            # end of a payload to 4 bytes).
            got = listener.payloads(prefix + name)
            assert len(got) == len(in_bag), name
            for sent, (_, data) in zip(got, in_bag):
                assert sent[:len(data)] == data and not any(sent[len(data):]), name
        assert f'played {total} messages in 1 pass(es)' in outputs[prefix[1:]]
    clock = [deserialize_message(d, Clock).clock for d in listener.payloads('/fast/clock')]
    assert [from_time(c) for c in clock] == [k * STEP for k in range(N)]
    nominal = (N - 1) * STEP / NS
    slow_span, fast_span = listener.span('/slow/joint_states'), listener.span(
        '/fast/joint_states')
    assert slow_span > 0.75 * nominal / 0.5, slow_span  # never early
    assert slow_span > 2.0 * fast_span, (slow_span, fast_span)


def test_topic_filter_start_offset_and_loop(tmp_path, processes, rclpy_context):
    bag = tmp_path / 'bag'
    recorded = write_bag(bag)
    listener = Listener(rclpy_context, ['/loop'])
    args = ['player', '--ros-args', '-p', f'bag:={bag}', '-p', "topics:=['joint_states']",
            '-p', 'start_offset:=0.5', '-p', 'loop:=true', '-p', 'rate:=4',
            '-p', f'wait_for_subscribers:={TIMEOUT}']
    for rule in remaps('/loop'):
        args += ['-r', rule]
    player = processes.start(args)
    # From 0.5 s on: joint_states 10..19 (and /clock, added for sim-time nodes), no /extra.
    offset = [d for stamp, d in recorded['/joint_states'] if stamp >= T0 + 500_000_000]
    assert len(offset) == N // 2
    passes = 3
    ok = listener.spin_until(lambda: len(listener.got['/loop/joint_states'])
                             >= passes * len(offset))
    output = processes.stop(player, signal.SIGINT)
    assert ok, output
    assert player.returncode == 0, output
    got = listener.payloads('/loop/joint_states')
    assert got == (offset * (len(got) // len(offset) + 1))[:len(got)]
    clock = listener.payloads('/loop/clock')
    clock_offset = [d for stamp, d in recorded['/clock'] if stamp >= T0 + 500_000_000]
    assert len(clock) >= 2 * len(clock_offset)
    assert clock[:2 * len(clock_offset)] == clock_offset * 2
    assert listener.got['/loop/extra'] == []


def test_bad_arguments_exit_with_one_line(tmp_path, processes):
    bag = tmp_path / 'bag'
    write_bag(bag)
    cases = {
        'missing': (['player', '--ros-args', '-p', f'bag:={tmp_path / "nope"}'],
                    'is not a bag folder'),
        'topic': (['player', '--ros-args', '-p', f'bag:={bag}', '-p', "topics:=['/nope']"],
                  "['/nope'] not in bag"),
        'rate': (['twolink', 'play', str(bag), '--rate', '0'], 'player.rate: must be > 0'),
        # The node's own check is the schema's (its bounds are written there only).
        'delay': (['player', '--ros-args', '-p', f'bag:={bag}', '-p', 'delay:=-1.0'],
                  'player.delay: must be >= 0, got -1.0'),
    }
    procs = {name: processes.start(args) for name, (args, _) in cases.items()}
    for name, proc in procs.items():
        out, _ = proc.communicate(timeout=TIMEOUT)
        assert proc.returncode == 2, (name, out)
        lines = [line for line in out.splitlines() if line.strip()]
        assert len(lines) == 1 and cases[name][1] in lines[0], (name, out)


# -- a recorded lockstep run of the real graph ------------------------------------------

RUN_DURATION = 0.2  # [s] sim time: 200 control steps at 1 kHz
PAPER = ROOT / 'config' / 'paper.yaml'


@pytest.fixture(scope='module')
def lockstep_run(tmp_path_factory):
    """Record ``twolink run config/paper.yaml`` (one process per node) into a bag."""
    bag = tmp_path_factory.mktemp('run') / 'bag'
    proc = subprocess.run([str(BIN / 'twolink'), 'run', str(PAPER), '--duration',
                           str(RUN_DURATION), '--bag', str(bag), '--no-report'],
                          cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    scenario = dataclasses.replace(load_scenario(PAPER), duration=RUN_DURATION)
    return bag, scenario, simulate(scenario)


def _stamp(msg) -> int:
    stamp = msg.clock if hasattr(msg, 'clock') else msg.header.stamp
    return from_time(stamp)


def test_lockstep_run_is_recorded_completely(lockstep_run):
    bag, scenario, expected = lockstep_run
    steps = scenario.steps + 1  # k = 0 .. steps-1, one message each per node and topic
    info = bag_info(bag)
    assert (info.version, info.storage) == (9, 'mcap')
    by_topic = {}
    for topic, _, msg in messages(bag):
        by_topic.setdefault(topic, []).append(msg)
    period = scenario.plant.period_ns
    params = read_params_files(PAPER)
    window = params['trajectory']['points_per_message']
    assert params['disturbance']['points_per_message'] == window
    every = int(round(scenario.plant.rate / params['plant']['clock_rate']))
    # The plant publishes joint_states and the lumped disturbance once per step, /clock
    # every `every` steps; the controller one command and one state per step. The
    # trajectory and disturbance nodes publish windows of `window` steps, every window
    # that starts at or before the last /clock + window. No tip wrench here.
    clocks = list(range(0, steps, every))
    windows = list(range(0, clocks[-1] + window + 1, window))
    published = {'/joint_states': steps,
                 '/plant/lumped_disturbance': steps, '/controller/commands': steps,
                 '/controller/state': steps, '/reference': len(windows),
                 '/disturbance/torque': len(windows), '/disturbance/tip_wrench': 0}
    logs = {p.name: p.read_text()[-2000:] for p in (bag.parent / 'bag-logs').glob('*.log')}
    assert {t: info.topics[t].count for t in published} == published, logs
    # /clock also goes out at a step that waited CLOCK_NUDGE (wall) without one: on a
    # loaded machine a slow step, so more clocks may come, each at a step of its own.
    clock = [_stamp(m) for m in by_topic['/clock']]
    assert {k * period for k in clocks} <= set(clock), clock
    assert clock == sorted(set(clock)) and all(s % period == 0 for s in clock), clock
    assert clock[-1] < steps * period, clock
    starts = {'/reference': windows, '/disturbance/torque': windows}
    for topic, n in published.items():
        if n and topic != '/controller/commands':
            assert [_stamp(m) for m in by_topic[topic]] == [
                k * period for k in starts.get(topic, range(n))], \
                topic  # strictly increasing, none missing, none twice
    for topic in ('/reference', '/disturbance/torque'):  # each window: consecutive steps
        for msg in by_topic[topic]:
            assert [from_time(p.time_from_start) for p in msg.points] == \
                [i * period for i in range(window)], topic
    js = by_topic['/joint_states']
    np.testing.assert_allclose([m.position for m in js], expected.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose([m.velocity for m in js], expected.v, rtol=0, atol=1e-9)
    np.testing.assert_allclose([m.data for m in by_topic['/controller/commands']],
                               expected.tau, rtol=0, atol=1e-9)
    np.testing.assert_allclose([m.effort for m in by_topic['/plant/lumped_disturbance']],
                               expected.phi, rtol=0, atol=1e-9)


def test_replay_into_fresh_controller_reproduces_commands(lockstep_run, processes,
                                                          rclpy_context):
    bag, scenario, _ = lockstep_run
    recorded = [m.data.tolist() for _, _, m in messages(bag, ['/controller/commands'])]
    # A fresh controller in namespace /replay: joint_states, reference and its commands
    # resolve to /replay/...; the player feeds it the bag's inputs (and /clock).
    commands = []
    node = Node('test_commands', context=rclpy_context)
    node.create_subscription(Float64MultiArray, '/replay/controller/commands',
                             lambda m: commands.append(list(m.data)), profiles.LOCKSTEP_QOS)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    controller = processes.start(['controller', '--ros-args', '--params-file', str(PAPER),
                                  '-r', '__ns:=/replay'])
    player = processes.start(['twolink', 'play', str(bag), '--topics', '/joint_states',
                              '/reference', '--wait-for-subscribers', str(TIMEOUT),
                              '--remap', '/joint_states:=/replay/joint_states',
                              '/reference:=/replay/reference'])
    ok = spin_until(executor, lambda: len(commands) >= len(recorded), 2 * TIMEOUT)
    player_out = processes.stop(player)
    controller_out = processes.stop(controller)
    assert ok, (len(commands), len(recorded), player_out, controller_out)
    assert commands == recorded  # bit for bit: same inputs, same order, same floats
