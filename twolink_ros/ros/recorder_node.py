"""
Recorder node: the graph's topics into a rosbag2 bag (MCAP, metadata version 9).

ROS parameters:
  bag: output folder; '' gives rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory.
  storage: 'mcap' (default, as Jazzy's ``ros2 bag record``) or 'sqlite3'.
  topics: names to record; relative names resolve in the node's namespace. The default
    is every topic of the graph (``DEFAULT_TOPICS``).
  overwrite: replace an existing bag folder (never anything that is not a bag).
  mode: 'lockstep' or 'realtime', as for the other nodes: gives the durability of the
    graph's topics until their publishers are seen.
  flush_interval: [s] (default ``FLUSH_INTERVAL``, 0.05) how much writing may stay
    unflushed: the MCAP chunk being filled is closed and written (sqlite3: committed)
    at the first message this long after the last flush, and by a timer when messages
    pause. A SIGKILL (any death of the process; not a power cut: no fsync) loses at most
    the messages received in the last flush_interval + ``BATCH`` (measured:
    bench_recorder.py part (c), BENCHMARKS.md);
    ``twolink bag reindex BAG`` then rebuilds summary and metadata.yaml. 0 flushes
    after every message.

Every message is written as the serialized CDR bytes it arrived as, stamped with its
receive time on the node clock (sim time with ``use_sim_time``); takes are batched, so
that is the time it was taken, at most ``BATCH`` (5 ms) late. Subscriptions are
reliable and KEEP_ALL, so nothing is dropped on this side; transient-local where the
publishers are, so samples published just before the match still arrive.

Readiness: once every requested topic has a subscription the node logs
``recording N topics into PATH``; from then on its subscriptions (node name
``recorder``) are visible in the graph, e.g. with ``get_subscriptions_info_by_topic``.
Matching is what a supervisor must wait for (discovery can take seconds): the node
publishes on /diagnostics (``diagnostic_msgs/DiagnosticArray``, MONITOR_QOS) one
DiagnosticStatus named by the node's full name (``/recorder``, ``STATUS_NAME``, in a
namespace ``/<namespace>/recorder``) whose values are, for every
recorded topic, ``<absolute topic name>`` -> the number of publishers its
subscription(s) on that topic have matched (``Subscription.get_publisher_count()``,
summed over the topic's types; /diagnostics counts the recorder's own publisher), and
``bag`` -> the bag folder. It is published when a count changes (checked every
``GRAPH_PERIOD``) and repeated every ``STATUS_PERIOD``; level OK once every topic has
a publisher, WARN before, ERROR after a write failed. A sample published before the
match is recorded only on a transient-local topic (the lockstep graph's).

Parameters: the bag also holds what each node ran with. For every node that publishes a
recorded topic (other than /diagnostics), once its parameter services answer, the
recorder reads all its parameters and writes them as one
rcl_interfaces/msg/ParameterEvent (``new_parameters``, ``node`` its full name) on
/parameter_events; later events of those nodes (a live
``ros2 param set``) are recorded as they come. The status value ``parameters`` lists the
nodes whose parameters are in the bag (``twolink run`` waits for its graph's in
lockstep). A node without parameter services is recorded without them.

Stopping: SIGINT, SIGTERM or SIGHUP, once or any number of times, ends the recording:
the handlers only set ``done`` (never an exception in the middle of a write); the node
goes on taking what its publishers still send (STOP_QUIET, STOP_LINGER: nodes signalled
at once finish their step after the signal), then run() calls ``finish()``, which
writes what the subscriptions still hold, closes the bag (metadata.yaml) and prints
the counts. A write that fails (disk full, I/O error) stops the node with exit code 1
and one line on stderr naming the bag and the messages per topic saved up to the
failure; the file is left without summary and ``twolink bag reindex`` makes it
readable once there is space for a copy.
"""

from dataclasses import dataclass, field
import importlib
import signal
import sys
import time
from typing import Dict, List, Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterEvent
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, qos_profile_parameter_events,
                       QoSProfile, ReliabilityPolicy)
from rclpy.serialization import deserialize_message

from twolink_ros.bag.parameters import event_bytes, value_of
from twolink_ros.bag.qos import to_bag
from twolink_ros.bag.writer import BagWriteError, BagWriter, prepare_output
from twolink_ros.core import topics as t
from twolink_ros.core.errors import ConfigError
from twolink_ros.core.params import RECORDER
from twolink_ros.core.topics import (PARAMETER_EVENT_TYPE, PARAMETER_EVENTS, RECORDED_PARAMETERS,
                                     RECORDER_STATUS, TYPES)
from twolink_ros.ros import compat
from twolink_ros.ros import profiles
from twolink_ros.ros.node_main import run, spin_until_done
from twolink_ros.ros.parameters import declare
from twolink_ros.ros.profiles import counted

# Every topic of the graph. Their known types (core.topics.TYPES) let the recorder subscribe
# before any publisher exists: a volatile sample published before that is lost.
DEFAULT_TOPICS = tuple(TYPES)
GRAPH_PERIOD = 0.2  # [s] how often publishers are looked up (types, QoS, matches)
STATUS_PERIOD = 1.0  # [s] the recorder's status is repeated this often (late listeners)
STATUS_NAME = RECORDER_STATUS
# Exit code of a recording that could not be written (disk full): a node failed.
WRITE_FAILED = 1
BATCH = 0.005  # [s] shortest time between two batches of takes
BURST = 1000  # messages taken per topic and batch at most
PARAMETERS_PATIENCE = 10.0  # [s] a node whose parameter services do not answer: none
# A service answer can be lost when the client is found before the server's reply writer
# has matched its reader (DDS discovers each side on its own): ask again this often.
PARAMETERS_ASK_AGAIN = 2.0  # [s]
# After a stop signal the recorder goes on taking what the graph still sends until its
# publishers have left, or none sent anything for STOP_QUIET s, at most STOP_LINGER s:
# `ros2 launch` signals every node at once, and the others finish their step and wait
# for this node's acknowledgements after the signal (`twolink run` stops it last).
STOP_QUIET = 1.0  # [s]
STOP_LINGER = 3.0  # [s]


def message_class(msgtype: str):
    """Import the Python class of 'pkg/msg/Name' (rosidl_runtime_py is not needed)."""
    parts = msgtype.split('/')
    if len(parts) != 3 or not all(parts):
        raise ConfigError(f'message type {msgtype!r} is not of the form pkg/msg/Name')
    try:
        return getattr(importlib.import_module(f'{parts[0]}.{parts[1]}'), parts[2])
    except (ImportError, AttributeError):
        raise ConfigError(f'message type {msgtype!r} is not installed') from None


def recording_qos(durability: DurabilityPolicy,
                  reliability: ReliabilityPolicy = ReliabilityPolicy.RELIABLE) -> QoSProfile:
    """Return a KEEP_ALL profile: the reader never drops a sample it has received."""
    return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=reliability,
                      durability=durability)


@dataclass
class _Stream:
    """One subscription: a topic with one type and one QoS."""

    topic: str
    msgtype: str
    qos: QoSProfile
    sub: object = None
    type_hash: Optional[str] = None
    conn: object = None  # the bag connection, once a message came


@dataclass
class _ParameterSource:
    """A node whose parameters go into the bag: its service clients and where it is."""

    node: str  # full name
    list_client: object
    get_client: object
    seen_at: float  # [s] monotonic, when it was first seen publishing
    state: str = 'waiting'  # -> 'asking' -> 'recorded', or 'none' (no answer)
    values: dict = field(default_factory=dict)  # name -> (type, value), as in the bag
    asked_at: float = 0.0  # [s] monotonic, when the questions last went out
    pending: object = None  # (client, future) of the question in flight


class RecorderNode(Node):
    """Subscribes to the requested topics (raw) and writes every message to a bag."""

    # node_main: keep rclpy's SingleThreadedExecutor. With the EventsExecutor of rclpy
    # 7.1.6 the recorder lost messages under a backlog (60000 messages as in
    # bench_recorder.py: 44848 and 59354 written in 2 of 8 runs); with this one, none.
    executor_kind = 'single'

    def __init__(self, **kwargs):
        super().__init__('recorder', **kwargs)
        self.done = False
        self.signalled = False
        self._last_message = time.monotonic()
        self._stop_on_signals()
        p = declare(self, RECORDER, 'recorder')
        bag, storage, names, overwrite, self.mode, flush_interval = (p[k] for k in (
            'bag', 'storage', 'topics', 'overwrite', 'mode', 'flush_interval'))
        if not names:  # (the bounds and choices of its values are the schema's: declare)
            raise ConfigError('topics: no topic to record')
        bag = bag or time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
        # Resolve names here: the bag holds absolute names, as rosbag2 records them.
        self._known = {self.resolve_topic_name(k): v for k, v in TYPES.items()}
        # How the graph publishes its topics (transient-local in lockstep); any other
        # topic is assumed volatile until its publishers are seen.
        self._durability = {self.resolve_topic_name(k): profiles.qos_of(k, self.mode).durability
                            for k in TYPES}
        self.requested = list(dict.fromkeys(self.resolve_topic_name(n) for n in names))
        self.streams: Dict[str, List[_Stream]] = {name: [] for name in self.requested}
        self.ready = False
        self._finished = False
        self._bad_types = set()
        self._last_batch = 0.0
        self.exit_code = 0
        self._status = None  # the last published status values
        self._status_at = 0.0
        self.writer = BagWriter(prepare_output(bag, overwrite), storage, flush_interval)
        self._parameter_sources: Dict[str, _ParameterSource] = {}
        self._parameter_conn = None
        try:
            self.create_subscription(ParameterEvent, PARAMETER_EVENTS,
                                     self._on_parameter_event,
                                     qos_profile_parameter_events, raw=True)
            self.pub_status = self.create_publisher(DiagnosticArray, t.DIAGNOSTICS,
                                                    profiles.qos_of(t.DIAGNOSTICS, self.mode))
            self._refresh_graph()
            # Wall-clock timers: with use_sim_time the node clock stands still until the
            # plant starts, and the plant waits for this node's matches.
            steady = Clock(clock_type=ClockType.STEADY_TIME)
            self.create_timer(GRAPH_PERIOD, self._refresh_graph, clock=steady)
            if flush_interval > 0:
                self.create_timer(flush_interval, self._flush_due, clock=steady)
        except BaseException:
            # run() calls finish() only for a constructed node: leave a valid bag anyway.
            self.finish()
            raise

    def _stop_on_signals(self) -> None:
        # Python's SIGINT handler raises KeyboardInterrupt wherever the main thread is,
        # which can fall between taking a message and writing it (the message is lost)
        # or inside the storage writer (the file is corrupt). Here a signal only sets
        # `done`: run() leaves its spin loop within one spin period and calls finish().
        def stop(signum, frame):
            self.done = self.signalled = True

        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            try:
                signal.signal(sig, stop)
            except ValueError:  # not the main thread (embedded): keep rclpy's handlers
                return

    # -- subscriptions ------------------------------------------------------------------

    def _default_qos(self, topic: str, publishers) -> QoSProfile:
        # As rosbag2 adapts: transient-local / reliable only if every publisher offers it.
        if publishers:
            durable = all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                          for p in publishers)
            reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                           for p in publishers)
        else:
            durable = self._durability.get(topic) == DurabilityPolicy.TRANSIENT_LOCAL
            reliable = True
        return recording_qos(
            DurabilityPolicy.TRANSIENT_LOCAL if durable else DurabilityPolicy.VOLATILE,
            ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT)

    def _subscribe(self, stream: _Stream) -> None:
        cls = message_class(stream.msgtype)
        # No QoS event handlers: _refresh_graph reports and fixes what they would warn
        # about, and each handler costs the executor a wait-set entry on every wake.
        stream.sub = self.create_subscription(
            cls, stream.topic, lambda data, s=stream: self._on_message(s, data), stream.qos,
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False),
            raw=True)

    def _refresh_graph(self) -> None:
        """Subscribe to newly seen types; adapt QoS to publishers that could not match."""
        graph = dict(self.get_topic_names_and_types())
        for topic in self.requested:
            publishers = self.get_publishers_info_by_topic(topic)
            types = list(graph.get(topic, []))
            if topic in self._known and self._known[topic] not in types:
                types.insert(0, self._known[topic])
            for msgtype in types:
                mine = [s for s in self.streams[topic] if s.msgtype == msgtype]
                pubs = [p for p in publishers if p.topic_type == msgtype]
                if not mine:
                    self._add_stream(topic, msgtype, pubs)
                else:
                    self._adapt(mine[-1], pubs)
            if topic != t.DIAGNOSTICS:  # any node may report there, recorders too
                self._find_parameter_sources(publishers)
        self._ask_parameters()
        if not self.ready and all(self.streams.values()):
            self.ready = True
            self.get_logger().info(
                f'recording {len(self.requested)} topics into {self.writer.path} '
                f'({self.writer.storage})')
        self._publish_status()

    def matched(self) -> Dict[str, int]:
        """Return topic -> publishers matched by its subscriptions (the readiness)."""
        return {topic: sum(s.sub.get_publisher_count() for s in streams)
                for topic, streams in self.streams.items()}

    def _publish_status(self) -> None:
        matched = self.matched()
        values = [KeyValue(key=k, value=str(v)) for k, v in matched.items()]
        values.append(KeyValue(key='bag', value=str(self.writer.path)))
        values.append(KeyValue(key=RECORDED_PARAMETERS, value=','.join(sorted(
            s.node for s in self._parameter_sources.values() if s.state == 'recorded'))))
        now = time.monotonic()
        if values == self._status and now - self._status_at < STATUS_PERIOD:
            return
        self._status, self._status_at = values, now
        status = DiagnosticStatus(name=self.get_fully_qualified_name(), hardware_id='',
                                  values=values)
        if self.writer.error is not None:
            status.level, status.message = DiagnosticStatus.ERROR, str(self.writer.error)
        elif all(matched.values()):
            status.level, status.message = DiagnosticStatus.OK, 'recording'
        else:
            waiting = sum(1 for n in matched.values() if not n)
            status.level = DiagnosticStatus.WARN
            status.message = f'no publisher matched on {counted(waiting, "topic")}'
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_status.publish(msg)

    def _add_stream(self, topic: str, msgtype: str, pubs) -> None:
        if (topic, msgtype) in self._bad_types:
            return
        stream = _Stream(topic, msgtype, self._default_qos(topic, pubs))
        try:
            self._subscribe(stream)
        except ConfigError as err:
            self._bad_types.add((topic, msgtype))
            self.get_logger().error(f'{topic}: not recorded: {err}')
            return
        if self.streams[topic]:
            self.get_logger().warn(f'{topic}: also published as {msgtype}; recording both')
        self.streams[topic].append(stream)

    def _adapt(self, stream: _Stream, pubs) -> None:
        # A volatile or best-effort publisher cannot match a transient-local or reliable
        # reader; replace the reader by one that matches every publisher.
        qos = stream.qos
        if pubs and stream.type_hash is None:
            stream.type_hash = str(pubs[0].topic_type_hash)
        lower = [p for p in pubs
                 if (qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
                     and p.qos_profile.durability != DurabilityPolicy.TRANSIENT_LOCAL)
                 or (qos.reliability == ReliabilityPolicy.RELIABLE
                     and p.qos_profile.reliability != ReliabilityPolicy.RELIABLE)]
        if not lower:
            return
        new = self._default_qos(stream.topic, pubs)
        self.get_logger().warn(
            f'{stream.topic}: publisher {profiles.endpoint_node(lower[0])} offers '
            f'{lower[0].qos_profile.durability.name.lower()}/'
            f'{lower[0].qos_profile.reliability.name.lower()}; resubscribing '
            f'{new.durability.name.lower()}/{new.reliability.name.lower()}')
        self._drain(stream)
        self.destroy_subscription(stream.sub)
        stream.qos = new
        self._subscribe(stream)

    # -- parameters ---------------------------------------------------------------------

    def _find_parameter_sources(self, publishers) -> None:
        for info in publishers:
            node = info.node_namespace.rstrip('/') + '/' + info.node_name
            if (node in self._parameter_sources or info.node_name.startswith('_')
                    or node == self.get_fully_qualified_name()):
                continue
            self._parameter_sources[node] = _ParameterSource(
                node, self.create_client(ListParameters, f'{node}/list_parameters'),
                self.create_client(GetParameters, f'{node}/get_parameters'),
                time.monotonic())

    def _ask_parameters(self) -> None:
        now = time.monotonic()
        for source in self._parameter_sources.values():
            if source.state == 'asking' and now - source.asked_at > PARAMETERS_ASK_AGAIN:
                self._ask_names(source)  # the question or its answer was lost
            if source.state != 'waiting':
                continue
            if source.list_client.service_is_ready() and source.get_client.service_is_ready():
                self._ask_names(source)
            elif now - source.seen_at > PARAMETERS_PATIENCE:
                source.state = 'none'
                self.get_logger().warn(f'{source.node}: no parameter services; its '
                                       'parameters are not in the bag')

    def _ask(self, source: _ParameterSource, client, request, on_answer) -> None:
        if source.pending is not None:
            source.pending[0].remove_pending_request(source.pending[1])
        future = client.call_async(request)
        source.state, source.asked_at, source.pending = 'asking', time.monotonic(), (
            client, future)
        # Only the answer to the question in flight counts: one asked again may come late.
        future.add_done_callback(
            lambda f: on_answer(f) if source.pending and source.pending[1] is f else None)

    def _ask_names(self, source: _ParameterSource) -> None:
        self._ask(source, source.list_client, ListParameters.Request(),
                  lambda f: self._on_names(source, f))

    def _on_names(self, source: _ParameterSource, future) -> None:
        if future.exception() is not None or future.result() is None:
            source.state, source.pending = 'none', None
            return
        names = list(future.result().result.names)
        self._ask(source, source.get_client, GetParameters.Request(names=names),
                  lambda f: self._on_values(source, names, f))

    def _on_values(self, source: _ParameterSource, names, future) -> None:
        source.pending = None
        if future.exception() is not None or future.result() is None:
            source.state = 'none'
            return
        source.values = {name: value_of(value)
                         for name, value in zip(names, future.result().values)}
        self._write_parameters(event_bytes(
            source.node, self.get_clock().now().nanoseconds,
            new=[(name, *typed) for name, typed in source.values.items()]))
        source.state = 'recorded'
        self._publish_status()

    def _on_parameter_event(self, data: bytes) -> None:
        # A live change of a node whose parameters are in the bag (not a stranger's).
        try:
            event = deserialize_message(data, ParameterEvent)
        except Exception:  # noqa: B902 -- bytes that are no ParameterEvent: not ours
            return
        source = self._parameter_sources.get(event.node)
        if source is None or source.state != 'recorded':
            return
        # Only what differs from the bag's values: an event published before the
        # recorder read the node (its declarations) may arrive after it.
        changed = []
        for p in (*event.new_parameters, *event.changed_parameters):
            typed = value_of(p.value)
            if source.values.get(p.name) != typed:
                source.values[p.name] = typed
                changed.append((p.name, *typed))
        deleted = [(p.name, *value_of(p.value)) for p in event.deleted_parameters
                   if source.values.pop(p.name, None) is not None]
        if changed or deleted:
            self._write_parameters(event_bytes(
                event.node, self.get_clock().now().nanoseconds, changed=changed,
                deleted=deleted))

    def _write_parameters(self, data: bytes) -> None:
        if self.writer.error is not None:
            return
        try:
            if self._parameter_conn is None:
                self._parameter_conn = self.writer.connection(
                    PARAMETER_EVENTS, PARAMETER_EVENT_TYPE,
                    [to_bag(qos_profile_parameter_events)])
            self.writer.write(self._parameter_conn, self.get_clock().now().nanoseconds, data)
        except BagWriteError:
            self._failed()

    # -- writing ------------------------------------------------------------------------

    def _connect(self, stream: _Stream):
        # The QoS of the subscription that receives the first message is recorded.
        stream.conn = self.writer.connection(stream.topic, stream.msgtype,
                                             [to_bag(stream.qos)], stream.type_hash)
        return stream.conn

    def _write(self, stream: _Stream, data: bytes) -> None:
        self._last_message = time.monotonic()
        if self.writer.error is not None:
            return  # failed: the node is stopping; what came is lost anyway
        try:
            self.writer.write(stream.conn or self._connect(stream),
                              self.get_clock().now().nanoseconds, data)
        except BagWriteError:
            self._failed()

    def _flush_due(self) -> None:
        try:
            self.writer.flush_due()
        except BagWriteError:
            self._failed()

    def _failed(self) -> None:
        # Reported once, by finish(): one line naming the bag and what was saved.
        self.done = True
        self.exit_code = WRITE_FAILED

    def _take(self, stream: _Stream) -> Optional[bytes]:
        return compat.take_serialized(stream.sub)

    def _on_message(self, stream: _Stream, data: bytes) -> None:
        self._write(stream, data)
        # Coalesce wakes: each executor wake costs about 0.6 ms of CPU (its wait set is
        # rebuilt in Python), far more than writing a message. So pause until BATCH s
        # after the last batch, then take what every subscription holds, bounded
        # (BURST per topic) so that a flood cannot hold off shutdown. Receive times
        # are then take times, at most BATCH late.
        pause = self._last_batch + BATCH - time.monotonic()
        if pause > 0:
            time.sleep(pause)
        for streams in self.streams.values():
            for other in streams:
                for _ in range(BURST):
                    data = self._take(other)
                    if data is None:
                        break
                    self._write(other, data)
        self._last_batch = time.monotonic()

    def _drain(self, stream: _Stream) -> None:
        data = self._take(stream)
        while data is not None:
            self._write(stream, data)
            data = self._take(stream)

    def spin_loop(self, executor) -> None:
        """Spin until stopped; after a signal, take what the graph still sends (STOP_*)."""
        spin_until_done(self, executor)
        if not self.signalled or self.exit_code:
            return
        start = time.monotonic()
        while time.monotonic() < start + STOP_LINGER:
            quiet = time.monotonic() - max(self._last_message, start)
            if quiet > STOP_QUIET or not any(
                    n for topic, n in self.matched().items() if topic != t.DIAGNOSTICS):
                return
            executor.spin_once(timeout_sec=0.05)

    def finish(self) -> None:
        """Write what the subscriptions still hold, close the bag, print the counts."""
        if self._finished:
            return
        self._finished = True
        # Signals still only set `done` here, so a second Ctrl-C cannot cut this short.
        try:
            for streams in self.streams.values():
                for stream in streams:
                    self._drain(stream)
            # A topic with no message is still listed (count 0), as rosbag2 does.
            for streams in self.streams.values():
                for stream in streams:
                    if stream.conn is None and self.writer.error is None:
                        self._connect(stream)
            self.writer.close()
        except BagWriteError:
            self.exit_code = WRITE_FAILED
        # On stdout/stderr even if rosout is gone (the context may be shut down).
        if self.writer.error is None:
            counts = ', '.join(f'{k}: {v}' for k, v in sorted(self.writer.counts.items()))
            print(f'[recorder] recorded {self.writer.total} messages into '
                  f'{self.writer.path} ({counts})', file=sys.stderr, flush=True)
            return
        saved = self.writer.saved
        counts = ', '.join(f'{k}: {v}' for k, v in sorted(saved.items()))
        print(f'[recorder] error: {self.writer.error}; saved {sum(saved.values())} messages '
              f'up to the failure ({counts or "none"}); run `twolink bag reindex '
              f'{self.writer.path}` once there is space for a copy', file=sys.stderr,
              flush=True)


def main(args=None) -> int:
    """Entry point of ``ros2 run twolink_ros recorder``."""
    return run(RecorderNode, args)


if __name__ == '__main__':
    sys.exit(main())
