"""
Base for nodes that publish a function of time: the trajectory and disturbance nodes.

lockstep: driven by the plant's /clock. Their output depends on time only, so on the
tick of step k they publish the value for step k+1 (and, on the first tick, for step 0
too): it is waiting at the controller and the plant before they need it, and the
critical path of a step is one round trip plant -> controller -> plant. The step grid
is ``rate`` (the plant's control rate, shared through the params file).
realtime: a wall-clock timer at ``rate``, stamped with the node clock.
"""

from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from twolink_ros.core.params import joints_from_params
from twolink_ros.ros import conversions as conv
from twolink_ros.ros import topics
from twolink_ros.ros.parameters import declare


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
        if self.mode == 'lockstep':
            self.create_subscription(Clock, topics.CLOCK, self._on_clock, self.qos)
        else:
            self.create_timer(1.0 / self.params['rate'], self._on_timer)

    def _on_clock(self, msg: Clock):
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
