"""
Player node: publish a bag's messages again, with their recorded timing.

ROS parameters:
  bag: bag folder (rosbag2: MCAP or sqlite3).
  rate: speed factor; 2.0 plays twice as fast.
  topics: topics to play, as named in the bag; unset = all.
  start_offset: [s] skip this much of the start of the bag (bag time).
  loop: play again from the start (and the offset) when the end is reached.
  clock: also play the bag's /clock when ``topics`` does not list it, so that nodes
    with ``use_sim_time`` follow the bag's time (default true).
  delay: [s] pause after the publishers are created, before the first message.
  wait_for_subscribers: [s] wait up to this long until every played topic but /clock
    has a subscriber (0: do not wait), so that a node started with the player sees
    the start.

Messages keep their recorded spacing: message i is published at
``t0 + (stamp_i - stamp_0) / rate`` on the wall clock, with ``stamp_0`` the first played
stamp of the pass; lateness does not accumulate. The serialized bytes from the bag are
published as they are (no deserialization). Each publisher uses the QoS recorded in the
bag (offered_qos_profiles), so transient-local reliable subscribers match. Remap topics
with ``--ros-args -r /old:=/new``. The node exits when done, unless ``loop``.
"""

from contextlib import closing
import sys
import threading
import time
from typing import Dict, Tuple

from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from twolink_ros.bag.qos import from_bag, PLAYBACK_DEPTH
from twolink_ros.bag.reader import bag_info, raw_messages
from twolink_ros.core import topics as t
from twolink_ros.core.errors import ConfigError
from twolink_ros.core.params import PLAYER
from twolink_ros.formats.fields import NS
from twolink_ros.ros.node_main import run
from twolink_ros.ros.parameters import declare
from twolink_ros.ros.recorder_node import message_class

WAIT_STEP = 0.05  # [s] polling period while waiting for subscribers


def playback_qos(profiles) -> QoSProfile:
    """
    Choose one publisher QoS for a topic recorded with ``profiles`` (one per publisher).

    As rosbag2 does: reliable / transient-local only if every recorded profile is.
    """
    if not profiles:
        return QoSProfile(depth=PLAYBACK_DEPTH)
    qos = from_bag(profiles[0])
    others = [from_bag(p) for p in profiles[1:]]
    if any(o.reliability != ReliabilityPolicy.RELIABLE for o in others):
        qos.reliability = ReliabilityPolicy.BEST_EFFORT
    if any(o.durability != DurabilityPolicy.TRANSIENT_LOCAL for o in others):
        qos.durability = DurabilityPolicy.VOLATILE
    return qos


class PlayerNode(Node):
    """Publishes the selected topics of a bag on a background thread, then sets done."""

    def __init__(self, **kwargs):
        super().__init__('player', **kwargs)
        self.done = False
        p = declare(self, PLAYER, 'player')
        bag, self.rate, self.start_offset, self.loop, clock, self.delay = (p[k] for k in (
            'bag', 'rate', 'start_offset', 'loop', 'clock', 'delay'))
        self.wait_subscribers = p['wait_for_subscribers']
        if not bag:  # (every bound of its values is the schema's, checked by declare)
            raise ConfigError('bag: no bag folder given (-p bag:=FOLDER)')
        self.info = bag_info(bag)
        self.selected = self._select(self._topics_param(), clock)
        self.publishers_by_topic: Dict[str, Tuple[str, object]] = {}
        for name in self.selected:
            topic = self.info.topics[name]
            pub = self.create_publisher(message_class(topic.msgtype), name,
                                        playback_qos(topic.qos))
            self.publishers_by_topic[name] = (topic.msgtype, pub)
        self.played = dict.fromkeys(self.selected, 0)
        self.passes = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._play, name='playback', daemon=True)
        self._thread.start()

    def _topics_param(self):
        try:
            return list(self.get_parameter('topics').value)
        except ParameterUninitializedException:
            return None

    def _select(self, wanted, clock: bool):
        names = list(self.info.topics)
        if wanted is None:
            return names
        wanted = ['/' + w.lstrip('/') for w in wanted]
        missing = [w for w in wanted if w not in self.info.topics]
        if missing:
            raise ConfigError(f'topics: {missing} not in bag {self.info.path} '
                              f'(it has {names})')
        if clock and t.CLOCK in self.info.topics and t.CLOCK not in wanted:
            wanted.append(t.CLOCK)
        return [n for n in names if n in wanted]

    # -- playback thread ----------------------------------------------------------------

    def _wait_for_subscribers(self) -> None:
        if not self.wait_subscribers:
            return
        deadline = time.monotonic() + self.wait_subscribers
        pubs = [p for n, (_, p) in self.publishers_by_topic.items() if n != t.CLOCK]
        while not self._stop.is_set() and time.monotonic() < deadline:
            if all(p.get_subscription_count() > 0 for p in pubs):
                return
            self._stop.wait(WAIT_STEP)
        lonely = [n for n, (_, p) in self.publishers_by_topic.items()
                  if n != t.CLOCK and p.get_subscription_count() == 0]
        if lonely and not self._stop.is_set():
            self.get_logger().warn(f'no subscriber after {self.wait_subscribers:g} s on '
                                   f'{lonely}; playing anyway')

    def _play_once(self) -> int:
        start_ns = self.info.start_ns + int(round(self.start_offset * NS))
        played = 0
        stamp0 = wall0 = None
        with closing(raw_messages(self.info.path, self.selected, start_ns)) as stream:
            for topic, msgtype, stamp, data in stream:
                expected_type, pub = self.publishers_by_topic[topic]
                if msgtype != expected_type:  # a second type on a topic cannot be played
                    continue
                if stamp0 is None:
                    stamp0, wall0 = stamp, time.monotonic()
                due = wall0 + (stamp - stamp0) / NS / self.rate
                wait = due - time.monotonic()
                if (wait > 0 and self._stop.wait(wait)) or self._stop.is_set():
                    break
                pub.publish(data)
                self.played[topic] += 1
                played += 1
        return played

    def _play(self) -> None:
        try:
            self._wait_for_subscribers()
            if self.delay and self._stop.wait(self.delay):
                return
            self.get_logger().info(
                f'playing {len(self.selected)} topics of {self.info.path} at rate '
                f'{self.rate:g}' + (', looping' if self.loop else ''))
            while not self._stop.is_set():
                played = self._play_once()
                if self._stop.is_set():
                    break
                self.passes += 1
                if not self.loop or played == 0:
                    break
            if not self._stop.is_set():
                self.get_logger().info(self._summary())
        except Exception as err:  # noqa: B902 - report, then let run() exit non-zero
            if not self._stop.is_set():
                self.get_logger().error(f'playback failed: {err}')
                self.exit_code = 1
        finally:
            self.done = True

    def _summary(self) -> str:
        counts = ', '.join(f'{k}: {v}' for k, v in self.played.items())
        return (f'played {sum(self.played.values())} messages in {self.passes} '
                f'pass(es) ({counts})')

    def finish(self) -> None:
        """Stop the playback thread (Ctrl-C or the end of the bag)."""
        self._stop.set()
        self._thread.join(timeout=5.0)


def main(args=None) -> int:
    """Entry point of ``ros2 run twolink_ros player``."""
    return run(PlayerNode, args)


if __name__ == '__main__':
    sys.exit(main())
