"""
The recorder node over DDS: counts, payloads, QoS, signals, overwrite protection.

A publisher node in the test process publishes on some of the graph's topics; the
recorder runs as a child process (``.venv/bin/recorder``) and the bag is read back with
rosbags. The test publishers use the graph's reliability and durability with KEEP_ALL
history, so that a writer never discards a sample the recorder has not acknowledged:
then "bag count == published count" is exact on any machine load.
"""

import random
import re
import signal
import time

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterEvent
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile
from rclpy.serialization import deserialize_message
from rclpy.task import Future
from rosbags.interfaces import QosDurability, QosReliability
from ruamel.yaml import YAML
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from support import spin_until
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from twolink_ros.bag.reader import bag_info, counts, raw_messages
from twolink_ros.bag.writer import BagWriter
from twolink_ros.core import topics
from twolink_ros.core.topics import PARAMETER_EVENTS, RECORDED_PARAMETERS
from twolink_ros.ros import profiles
from twolink_ros.ros.recorder_node import DEFAULT_TOPICS, STATUS_NAME

MATCH_TIMEOUT = 20.0  # [s] recorder start-up (imports, DDS discovery) on a loaded machine
ACK_TIMEOUT = Duration(seconds=15)


def keep_all(qos: QoSProfile) -> QoSProfile:
    """Return ``qos`` with KEEP_ALL history (the other policies decide matching)."""
    return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=qos.reliability,
                      durability=qos.durability)


class Publisher:
    """In-process publishers on graph topics; messages carry their index for checks."""

    def __init__(self, context, specs):
        self.node = Node('test_publisher', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.pubs = {name: self.node.create_publisher(cls, name, keep_all(qos))
                     for name, (cls, qos) in specs.items()}
        self.sent = {self.node.resolve_topic_name(name): [] for name in specs}

    def wait_matched(self, readers: int) -> None:
        ok = spin_until(self.executor, lambda: all(
            p.get_subscription_count() >= readers for p in self.pubs.values()),
            MATCH_TIMEOUT)
        assert ok, {n: p.get_subscription_count() for n, p in self.pubs.items()}

    def publish(self, name: str, i: int) -> None:
        pub = self.pubs[name]
        if pub.msg_type is JointState:
            msg = JointState(name=['joint1'], position=[float(i)])
        elif pub.msg_type is Float64MultiArray:
            msg = Float64MultiArray(data=[float(i), -float(i)])
        elif pub.msg_type is JointTrajectory:
            msg = JointTrajectory(joint_names=['joint1'],
                                  points=[JointTrajectoryPoint(effort=[float(i)])])
        else:
            msg = String(data=str(i))
        pub.publish(msg)
        self.sent[self.node.resolve_topic_name(name)].append(msg)

    def decoded(self, topic, payloads):
        """Decode recorded CDR bytes of ``topic`` (compare messages: padding is arbitrary)."""
        cls = type(self.sent[topic][0])
        return [deserialize_message(data, cls) for data in payloads]

    def wait_acked(self) -> None:
        for name, pub in self.pubs.items():
            assert pub.wait_for_all_acked(ACK_TIMEOUT), f'{name} not acknowledged'


def start_recorder(processes, bag, *params, ros_args=()):
    args = ['recorder', '--ros-args', '-p', f'bag:={bag}', *ros_args]
    for p in params:
        args += ['-p', p]
    return processes.start(args)


def recorded_counts(output: str):
    """Parse the counts of the recorder's summary line '... (/a: 3, /b: 0)'."""
    line = re.search(r'recorded (\d+) messages into \S+ \((.*)\)', output)
    assert line, output
    return {k: int(v) for k, v in (item.split(': ') for item in line.group(2).split(', '))}


def recorder_statuses(bag):
    """Return (name, values) of the recorder statuses in ``bag``; fail on any other status."""
    out = []
    for _, _, _, data in raw_messages(bag, [topics.DIAGNOSTICS]):
        for status in deserialize_message(data, DiagnosticArray).status:
            assert status.name.endswith(STATUS_NAME), status  # /recorder, /arm/recorder
            out.append((status.name, {kv.key: kv.value for kv in status.values}))
    return out


GRAPH_SPECS = {
    topics.JOINT_STATES: (JointState, profiles.LOCKSTEP_QOS),
    topics.COMMANDS: (Float64MultiArray, profiles.LOCKSTEP_QOS),
    topics.CONTROLLER_STATE: (JointState, profiles.monitor_qos('lockstep')),
}


def test_records_every_message_mcap_and_sqlite3(tmp_path, processes, rclpy_context):
    bags = {'mcap': tmp_path / 'mcap', 'sqlite3': tmp_path / 'sqlite3'}
    t_start = time.time_ns()
    recorders = {storage: start_recorder(processes, bag, f'storage:={storage}')
                 for storage, bag in bags.items()}
    # In a namespace, relative names resolve there; /clock and /diagnostics stay global.
    ns_bag = tmp_path / 'ns'
    ns_recorder = start_recorder(processes, ns_bag, ros_args=['-r', '__ns:=/arm'])
    pub = Publisher(rclpy_context, GRAPH_SPECS)
    pub.wait_matched(readers=2)
    sent = {topics.JOINT_STATES: 120, topics.COMMANDS: 80, topics.CONTROLLER_STATE: 50}
    for i in range(max(sent.values())):
        for name, n in sent.items():
            if i < n:
                pub.publish(name, i)
    pub.wait_acked()
    outputs = {s: processes.stop(p, signal.SIGINT) for s, p in recorders.items()}
    t_end = time.time_ns()
    ns_output = processes.stop(ns_recorder, signal.SIGINT)

    for storage, bag in bags.items():
        output = outputs[storage]
        assert recorders[storage].returncode == 0, output
        assert f'recording {len(DEFAULT_TOPICS)} topics into {bag}' in output
        info = bag_info(bag)
        assert (info.version, info.storage) == (9, storage)
        # The graph's topics; and the parameters of our publisher node if it answered
        # the recorder's request while it spun (test_params_live checks them).
        parameters = info.topics.pop(PARAMETER_EVENTS, None)
        assert set(info.topics) == {'/' + n.lstrip('/') for n in DEFAULT_TOPICS}
        expected = {t: len(pub.sent.get(t, [])) for t in info.topics}
        # The recorders' own status messages are on /diagnostics; nothing else is.
        expected[topics.DIAGNOSTICS] = statuses = len(recorder_statuses(bag))
        assert statuses == info.topics[topics.DIAGNOSTICS].count
        assert {t: v.count for t, v in info.topics.items()} == expected
        if parameters is not None:
            expected[PARAMETER_EVENTS] = parameters.count
        assert counts(bag) == expected  # the storage file agrees with metadata.yaml
        assert recorded_counts(output) == expected
        got = {}
        stamps = []
        for topic, msgtype, stamp, data in raw_messages(bag):
            got.setdefault(topic, []).append(data)
            stamps.append(stamp)
        for topic, sent in pub.sent.items():
            assert pub.decoded(topic, got[topic]) == sent, topic  # same values and order
        assert t_start < min(stamps) and max(stamps) < t_end  # receive time, node clock
        qos = {t: v.qos for t, v in info.topics.items()}
        assert all(len(q) == 1 and q[0].reliability == QosReliability.RELIABLE
                   for q in qos.values())
        assert qos['/joint_states'][0].durability == QosDurability.TRANSIENT_LOCAL
        assert qos['/controller/state'][0].durability == QosDurability.TRANSIENT_LOCAL
        assert qos['/diagnostics'][0].durability == QosDurability.VOLATILE
        meta = YAML(typ='safe').load((bag / 'metadata.yaml').read_text())
        entry = meta['rosbag2_bagfile_information']['topics_with_message_count'][0]
        assert entry['topic_metadata']['offered_qos_profiles'][0]['reliability'] == 'reliable'

    assert ns_recorder.returncode == 0, ns_output
    ns_topics = bag_info(ns_bag).topics
    assert {'/arm/joint_states', '/arm/controller/commands', '/clock',
            '/diagnostics'} <= set(ns_topics)
    assert not any(v.count for t, v in ns_topics.items() if t != topics.DIAGNOSTICS)
    assert len(recorder_statuses(ns_bag)) == ns_topics[topics.DIAGNOSTICS].count
    # /diagnostics is shared: each status is named by its recorder's full name.
    assert {name for name, _ in recorder_statuses(ns_bag)} == {'/recorder', '/arm/recorder'}


def test_signal_mid_stream_leaves_complete_bag(tmp_path, processes, rclpy_context):
    bags = {signal.SIGINT: tmp_path / 'int', signal.SIGTERM: tmp_path / 'term'}
    recorders = {sig: start_recorder(processes, bag) for sig, bag in bags.items()}
    pub = Publisher(rclpy_context, {topics.JOINT_STATES: GRAPH_SPECS[topics.JOINT_STATES],
                                    topics.CONTROLLER_STATE:
                                        GRAPH_SPECS[topics.CONTROLLER_STATE]})
    pub.wait_matched(readers=2)
    before = 200
    for i in range(before):
        for name in pub.pubs:
            pub.publish(name, i)
    pub.wait_acked()  # both recorders hold 0..before-1 before any signal
    total = 1200
    for i in range(before, total):
        for name in pub.pubs:
            pub.publish(name, i)
        if i == before + 100:
            for sig, proc in recorders.items():
                proc.send_signal(sig)
        time.sleep(0.0005)  # keeps the stream going for about a second
    for sig, proc in recorders.items():
        output = processes.stop(proc, sig)
        assert proc.returncode == 0, output
        bag = bags[sig]
        stored = {}
        for topic, _, _, data in raw_messages(bag):
            stored.setdefault(topic, []).append(data)
        for topic in pub.sent:
            n = len(stored.get(topic, []))
            # Everything received before the signal, in order, nothing skipped.
            assert before <= n <= total, (sig, topic, n)
            assert pub.decoded(topic, stored[topic]) == pub.sent[topic][:n], (sig, topic)
        assert recorded_counts(output) == {t: v.count for t, v in bag_info(bag).topics.items()}
        assert recorded_counts(output) == counts(bag)


def test_signal_to_every_node_at_once_keeps_what_they_send_after_it(
        tmp_path, processes, rclpy_context):
    """As `ros2 launch` stops a graph: the controller's last step comes after the signal."""
    bag = tmp_path / 'launch'
    recorder = start_recorder(processes, bag)
    pub = Publisher(rclpy_context, {topics.CONTROLLER_STATE:
                                    GRAPH_SPECS[topics.CONTROLLER_STATE]})
    pub.wait_matched(readers=1)
    for i in range(10):
        pub.publish(topics.CONTROLLER_STATE, i)
    pub.wait_acked()
    recorder.send_signal(signal.SIGINT)
    # The step a node finishes after the signal, late on a loaded machine: the stimulus,
    # not a wait (the recorder stopped within its spin period before: 10 recorded).
    time.sleep(0.5)
    pub.publish(topics.CONTROLLER_STATE, 10)
    pub.wait_acked()
    # Answer what the node was asked (the recorder reads its parameters), then leave: the
    # recorder closes once its publishers have left.
    pub.executor.spin_once(timeout_sec=0.1)
    pub.node.destroy_node()
    output = processes.stop(recorder, signal.SIGINT)
    assert recorder.returncode == 0, output
    assert recorded_counts(output)['/controller/state'] == 11, output


def test_adapts_to_volatile_publishers_and_unknown_types(tmp_path, processes,
                                                         rclpy_context):
    bag = tmp_path / 'bag'
    # disturbance/torque defaults to transient-local (lockstep); this publisher is
    # volatile, as in realtime mode: the recorder must resubscribe volatile to match.
    # /extra is no graph topic: its type comes from the graph once it is published.
    rec = start_recorder(processes, bag, "topics:=['disturbance/torque', '/extra']")
    # Publish only once the recorder has subscribed, so it has to adapt afterwards.
    probe = Node('test_probe', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(probe)
    assert spin_until(executor, lambda: probe.get_subscriptions_info_by_topic(
        '/disturbance/torque'), MATCH_TIMEOUT), processes.stop(rec)
    pub = Publisher(rclpy_context, {
        topics.DISTURBANCE_TORQUE: (JointTrajectory, profiles.REALTIME_QOS),
        '/extra': (String, profiles.MONITOR_QOS)})
    pub.wait_matched(readers=1)
    for i in range(30):
        for name in pub.pubs:
            pub.publish(name, i)
    pub.wait_acked()
    output = processes.stop(rec, signal.SIGINT)
    assert rec.returncode == 0, output
    assert 'resubscribing volatile/reliable' in output
    info = bag_info(bag)
    assert {t: v.count for t, v in info.topics.items() if t != PARAMETER_EVENTS} == {
        '/disturbance/torque': 30, '/extra': 30}
    assert info.topics['/extra'].msgtype == 'std_msgs/msg/String'
    assert info.topics['/disturbance/torque'].qos[0].durability == QosDurability.VOLATILE
    extra = [d for _, _, _, d in raw_messages(bag, ['/extra'])]
    assert pub.decoded('/extra', extra) == pub.sent['/extra']


def test_a_bad_value_is_the_schemas_one_line(tmp_path, processes):
    """The recorder's bounds and choices are its schema's, said as `twolink sim` says them."""
    cases = {'flush_interval:=100.0': 'error: recorder.flush_interval: must be >= 0, <= 60, '
                                      'got 100.0',
             'storage:=zip': "error: recorder.storage: must be one of ['mcap', 'sqlite3'], "
                             "got 'zip'"}
    procs = {line: start_recorder(processes, tmp_path / 'bag', value)
             for value, line in cases.items()}
    for line, proc in procs.items():
        out, _ = proc.communicate(timeout=30)
        assert proc.returncode == 2 and [x for x in out.splitlines() if x.strip()] == [line], out
    assert not (tmp_path / 'bag').exists()


def test_refuses_to_overwrite(tmp_path, processes, rclpy_context):
    old = tmp_path / 'old'
    BagWriter(old).close()
    before = sorted(p.name for p in old.iterdir())
    other = tmp_path / 'notes'
    other.mkdir()
    (other / 'keep.txt').write_text('not a bag')
    refused = start_recorder(processes, old)
    not_bag = start_recorder(processes, other, 'overwrite:=true')
    for proc, path in ((refused, old), (not_bag, other)):
        out, _ = proc.communicate(timeout=30)
        assert proc.returncode == 2, out
        errors = [line for line in out.splitlines() if line.strip()]
        assert len(errors) == 1 and errors[0].startswith('error: ') and str(path) in errors[0]
    assert sorted(p.name for p in old.iterdir()) == before
    assert (other / 'keep.txt').read_text() == 'not a bag'
    # With overwrite, the old bag is replaced by a new, valid one.
    replaced = start_recorder(processes, old, 'overwrite:=true', "topics:=['/clock']")
    # Readiness as a launcher sees it: the recorder's subscription shows in the graph.
    probe = Node('test_probe', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(probe)
    assert spin_until(executor, lambda: any(
        i.node_name == 'recorder' for i in probe.get_subscriptions_info_by_topic('/clock')),
        MATCH_TIMEOUT)
    output = processes.stop(replaced, signal.SIGINT)
    assert replaced.returncode == 0, output
    assert 'recording 1 topics into' in output and 'recorded 0 messages' in output
    assert {t: v.count for t, v in bag_info(old).topics.items()} == {'/clock': 0}


class StatusListener:
    """The recorder's status on /diagnostics, as a supervisor waiting for it sees it."""

    def __init__(self, context):
        self.node = Node('test_status_listener', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.last = None
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_status,
                                      profiles.MONITOR_QOS)

    def _on_status(self, msg):
        for status in msg.status:
            if status.name == STATUS_NAME:
                self.last = {kv.key: kv.value for kv in status.values}

    def wait_for(self, predicate, node_executor=None) -> dict:
        deadline = time.monotonic() + MATCH_TIMEOUT
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)
            if node_executor is not None:
                node_executor.spin_once(timeout_sec=0)
            if self.last is not None and predicate(self.last):
                return self.last
        raise AssertionError(f'recorder status never matched: {self.last}')


def test_status_counts_matched_publishers(tmp_path, processes, rclpy_context):
    bag = tmp_path / 'bag'
    rec = start_recorder(processes, bag, "topics:=['joint_states', 'controller/commands']")
    listener = StatusListener(rclpy_context)
    # Before any publisher: every recorded topic is listed with 0, and the bag (waited
    # for: an earlier test's publishers may take a moment to leave the graph).
    listener.wait_for(lambda s: {k: v for k, v in s.items() if k != RECORDED_PARAMETERS} == {
        '/joint_states': '0', '/controller/commands': '0', 'bag': str(bag)})
    # The counts rise as publishers (in two nodes) are matched.
    one = Publisher(rclpy_context, {topics.JOINT_STATES: GRAPH_SPECS[topics.JOINT_STATES]})
    listener.wait_for(lambda s: s['/joint_states'] == '1', one.executor)
    other = Node('test_second_publisher', context=rclpy_context)
    other.create_publisher(JointState, topics.JOINT_STATES, keep_all(profiles.LOCKSTEP_QOS))
    other.create_publisher(Float64MultiArray, topics.COMMANDS,
                           keep_all(profiles.LOCKSTEP_QOS))
    status = listener.wait_for(lambda s: s['/joint_states'] == '2'
                               and s['/controller/commands'] == '1', one.executor)
    assert status['bag'] == str(bag)
    # ... and fall when one goes away.
    other.destroy_node()
    listener.wait_for(lambda s: s['/joint_states'] == '1'
                      and s['/controller/commands'] == '0', one.executor)
    output = processes.stop(rec, signal.SIGINT)
    assert rec.returncode == 0, output


def test_sighup_and_repeated_signals_close_the_bag(tmp_path, processes, rclpy_context):
    rng = random.Random(7)
    mixed = [rng.choice([signal.SIGINT, signal.SIGTERM, signal.SIGHUP]) for _ in range(8)]
    plans = {'hup': [signal.SIGHUP], 'hup_twice': [signal.SIGHUP, signal.SIGHUP],
             'term_twice': [signal.SIGTERM, signal.SIGTERM], 'mixed': mixed}
    recorders = {name: start_recorder(processes, tmp_path / name) for name in plans}
    pub = Publisher(rclpy_context, {topics.JOINT_STATES: GRAPH_SPECS[topics.JOINT_STATES]})
    pub.wait_matched(readers=len(plans))
    for i in range(300):
        pub.publish(topics.JOINT_STATES, i)
    pub.wait_acked()
    for name, sigs in plans.items():
        for sig in sigs:
            if recorders[name].poll() is None:
                recorders[name].send_signal(sig)
            time.sleep(rng.uniform(0.0, 0.3))
    for name, proc in recorders.items():
        out, _ = proc.communicate(timeout=30)
        assert proc.returncode == 0 and 'Traceback' not in out, (name, out)
        bag = tmp_path / name
        assert (bag / 'metadata.yaml').is_file(), name
        assert bag_info(bag).topics['/joint_states'].count == 300, name
        assert recorded_counts(out) == counts(bag), name


class _LosesFirstAnswers(Node):
    """
    Publish, with parameter services that never answer their first question each.

    As a reply lost in DDS discovery looks to its client: the question was taken and no
    answer ever comes.
    """

    def __init__(self, context):
        super().__init__('loses_first_answers', context=context,
                         start_parameter_services=False)
        self.declare_parameter('gain', 7.5)
        self.asked = {'list': 0, 'get': 0}
        # Reentrant: a question left hanging must not hold the node's other callbacks.
        group = ReentrantCallbackGroup()
        self.create_service(ListParameters, '~/list_parameters', self._list,
                            callback_group=group)
        self.create_service(GetParameters, '~/get_parameters', self._get,
                            callback_group=group)
        self.create_publisher(JointState, topics.JOINT_STATES, keep_all(profiles.LOCKSTEP_QOS))

    async def _never(self):
        await Future()

    async def _list(self, request, response):
        self.asked['list'] += 1
        if self.asked['list'] == 1:
            await self._never()
        response.result.names = ['gain']
        return response

    async def _get(self, request, response):
        self.asked['get'] += 1
        if self.asked['get'] == 1:
            await self._never()
        response.values = [p.get_parameter_value() for p in self.get_parameters(request.names)]
        return response


def test_parameters_are_asked_again_when_an_answer_is_lost(tmp_path, processes,
                                                           rclpy_context):
    """A lost answer of a node's parameter services is asked again, not waited for forever."""
    bag = tmp_path / 'bag'
    rec = start_recorder(processes, bag, "topics:=['joint_states']")
    node = _LosesFirstAnswers(rclpy_context)
    listener = StatusListener(rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    listener.wait_for(lambda s: '/loses_first_answers' in s.get(RECORDED_PARAMETERS, ''),
                      executor)
    assert node.asked['list'] >= 2 and node.asked['get'] >= 2, node.asked  # asked again
    output = processes.stop(rec, signal.SIGINT)
    assert rec.returncode == 0, output
    events = [deserialize_message(data, ParameterEvent)
              for _, _, _, data in raw_messages(bag, [PARAMETER_EVENTS])]
    gains = [(e.node, p.name, p.value.double_value) for e in events for p in e.new_parameters]
    assert ('/loses_first_answers', 'gain', 7.5) in gains, gains
