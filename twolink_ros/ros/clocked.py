"""
Base for nodes that publish a function of time: the trajectory and disturbance nodes.

lockstep: driven by the plant's /clock. Their output depends on time only, so on the
tick of step k they publish the value for step k+1 (and, on the first tick, for step 0
too): it is waiting at the controller and the plant before they need it, and the
critical path of a step is one round trip plant -> controller -> plant. The step grid
is ``rate`` (the plant's control rate, shared through the params file).
realtime: a fixed-rate loop at ``rate`` on the steady clock (node_main.tick_loop),
stamped with the node clock.

The /clock subscription here is reliable and transient-local: the one of the node's
TimeSource (``use_sim_time``) is best-effort with depth 1, and a lost last tick would
stall the lockstep run. That second subscription is dropped (``own_clock_topic``) and
this one feeds the node clock, so every /clock is taken once per node.
"""

from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from twolink_ros.core.params import joints_from_params
from twolink_ros.ros import conversions as conv
from twolink_ros.ros import topics
from twolink_ros.ros.node_main import spin_until_done, tick_loop
from twolink_ros.ros.parameters import declare

NS = 1_000_000_000  # nanoseconds per second, for stamps


def own_clock_topic(node: Node):
    """
    Drop the /clock subscription of ``node``'s TimeSource; return the TimeSource.

    With ``use_sim_time`` rclpy's TimeSource subscribes to /clock (best-effort, depth 1)
    in every node. A node that already takes /clock reliably, or publishes it, gets
    every tick twice: one more DDS reader, one more message conversion and callback per
    step (about 100 us of CPU each on this project's machines). The caller feeds the
    node clock instead with ``source.clock_callback(msg)``: the node clock still
    follows sim time and ``use_sim_time`` keeps its value. rclpy has no public accessor
    for a node's TimeSource; without one (another rclpy), nothing changes and None is
    returned.
    """
    source = getattr(node, '_time_source', None)
    if source is None or not hasattr(source, 'clock_callback'):
        return None
    if source.ros_time_is_active:
        source.detach_node()
    return source


class ClockedSource(Node):
    """
    Declares ``schema``, then calls ``publish_at(stamp_ns)`` once per control instant.

    Subclasses build their core object from ``self.params`` and create publishers with
    ``self.qos`` in their ``__init__`` after calling this one; the trigger only fires
    once spinning starts.
    """

    executor_kind = 'events'  # node_main: the C++ EventsExecutor (no Python wait set)

    def __init__(self, name: str, schema):
        super().__init__(name)
        self.params = declare(self, schema, name)
        self.joints = joints_from_params(self.params)
        self.mode = self.params['mode']
        self.qos = topics.control_qos(self.mode)
        self.period_ns = int(round(1e9 / self.params['rate']))
        self._published_up_to = None
        self._clock_feed = None
        if self.mode == 'lockstep':
            self._clock_feed = own_clock_topic(self)
            self.create_subscription(Clock, topics.CLOCK, self._on_clock, self.qos)

    def spin_loop(self, executor):
        """Spin (node_main): realtime ticks at ``rate`` on this thread, else until done."""
        if self.mode == 'realtime':
            tick_loop(self, executor, self.period_ns, self._on_timer)
        else:
            spin_until_done(self, executor)

    def _on_clock(self, msg: Clock):
        if self._clock_feed is not None:
            self._clock_feed.clock_callback(msg)  # the node clock follows sim time
        ahead = conv.from_time(msg.clock) + self.period_ns
        first = (conv.from_time(msg.clock) if self._published_up_to is None
                 else self._published_up_to + self.period_ns)
        for stamp in range(first, ahead + 1, self.period_ns):
            self.publish_at(stamp)
        self._published_up_to = max(ahead, self._published_up_to or ahead)

    def _on_timer(self):
        self.publish_at(self.get_clock().now().nanoseconds)

    def publish_at(self, stamp_ns: int) -> None:
        """Publish this node's output for time ``stamp_ns``."""
        raise NotImplementedError
