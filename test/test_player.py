"""
The player node over DDS: order, counts, bytes, rate, filter, offset, loop, clock.

The test writes a small bag with rosbags, plays it with ``.venv/bin/player`` or
``twolink play`` (child processes, topics remapped so that players run side by side)
and subscribes raw in this process. Timing checks are loose on purpose: a player can
be late on a loaded machine but never early, so "rate 0.5 takes at least twice as long
as rate 2" holds with a wide margin (the ideal ratio is 4).
"""

import signal

from builtin_interfaces.msg import Time
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from support import spin_until
from twolink_ros.bag.qos import to_bag
from twolink_ros.bag.reader import raw_messages
from twolink_ros.bag.writer import BagWriter
from twolink_ros.ros import topics

T0 = 1_700_000_000_000_000_000  # [ns] bag start, any epoch time
STEP = 50_000_000  # [ns] spacing of /clock and /joint_states
N = 20  # messages on /clock and /joint_states; half as many on /extra
TIMEOUT = 30.0  # [s] start-up plus playback on a loaded machine
QOS = {'/clock': topics.LOCKSTEP_QOS, '/joint_states': topics.LOCKSTEP_QOS,
       '/extra': topics.MONITOR_QOS}


def write_bag(path):
    """Write the test bag; return its payloads per topic, in recording order."""
    with BagWriter(path) as bag:
        conns = {name: bag.connection(name, msgtype, [to_bag(QOS[name])]) for name, msgtype
                 in (('/clock', 'rosgraph_msgs/msg/Clock'),
                     ('/joint_states', 'sensor_msgs/msg/JointState'),
                     ('/extra', 'std_msgs/msg/String'))}
        for k in range(N):
            stamp = T0 + k * STEP
            sim = Time(sec=k * STEP // 10**9, nanosec=k * STEP % 10**9)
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
        for name, messages in recorded.items():
            # The bag's bytes as they are, in order, every message once (DDS may pad the
            # end of a payload to 4 bytes).
            got = listener.payloads(prefix + name)
            assert len(got) == len(messages), name
            for sent, (_, data) in zip(got, messages):
                assert sent[:len(data)] == data and not any(sent[len(data):]), name
        assert f'played {total} messages in 1 pass(es)' in outputs[prefix[1:]]
    clock = [deserialize_message(d, Clock).clock for d in listener.payloads('/fast/clock')]
    assert [c.sec * 10**9 + c.nanosec for c in clock] == [k * STEP for k in range(N)]
    nominal = (N - 1) * STEP / 1e9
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
        'rate': (['twolink', 'play', str(bag), '--rate', '0'], 'rate: 0.0 must be'),
    }
    procs = {name: processes.start(args) for name, (args, _) in cases.items()}
    for name, proc in procs.items():
        out, _ = proc.communicate(timeout=TIMEOUT)
        assert proc.returncode == 2, (name, out)
        lines = [line for line in out.splitlines() if line.strip()]
        assert len(lines) == 1 and cases[name][1] in lines[0], (name, out)
