"""Read a rosbag2 bag (MCAP or sqlite3, metadata version <= 9) without rclpy."""

from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Iterable, Iterator, Optional, Tuple

from rosbags.interfaces import Qos
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.errors import ReaderError
from rosbags.typesys import get_typestore, Stores
from ruamel.yaml import YAML

from twolink_ros.bag.salvage import storage_files
from twolink_ros.core.errors import ConfigError


@dataclass(frozen=True)
class TopicInfo:
    """One recorded topic: type 'pkg/msg/Name', message count, offered QoS profiles."""

    name: str
    msgtype: str
    count: int
    qos: Tuple[Qos, ...]


@dataclass(frozen=True)
class BagInfo:
    """What metadata.yaml says about a bag; times in integer nanoseconds."""

    path: Path
    version: int
    storage: str
    start_ns: int
    duration_ns: int
    topics: Dict[str, TopicInfo]

    @property
    def message_count(self) -> int:
        """Return the number of messages over all topics."""
        return sum(t.count for t in self.topics.values())


def _open(path) -> Reader:
    path = Path(path)
    if not (path / 'metadata.yaml').is_file():
        if storage_files(path) and path.is_dir():
            raise ConfigError(f'bag {path} has no metadata.yaml (recording cut short?): '
                              f'run `twolink bag reindex {path}`')
        raise ConfigError(f'{path} is not a bag folder (no metadata.yaml)')
    try:
        reader = Reader(path)
        reader.open()
    except ReaderError as err:
        raise ConfigError(f'bag {path}: {err}') from None
    return reader


def bag_info(path) -> BagInfo:
    """Read version, storage, start, duration and topics of the bag at ``path``."""
    reader = _open(path)
    try:
        meta = YAML(typ='safe').load((Path(path) / 'metadata.yaml').read_text())
        meta = meta['rosbag2_bagfile_information']
        topics: Dict[str, TopicInfo] = {}
        for conn in reader.connections:
            old = topics.get(conn.topic)
            count = conn.msgcount + (old.count if old else 0)
            topics[conn.topic] = TopicInfo(conn.topic, old.msgtype if old else conn.msgtype,
                                           count, tuple(conn.ext.offered_qos_profiles))
        count = reader.message_count
        return BagInfo(Path(path), int(meta['version']), str(meta['storage_identifier']),
                       reader.start_time if count else 0,
                       reader.duration - 1 if count else 0, topics)
    finally:
        reader.close()


def raw_messages(path, topics: Optional[Iterable[str]] = None,
                 start_ns: Optional[int] = None) -> Iterator[Tuple[str, str, int, bytes]]:
    """
    Yield (topic, type, stamp ns, CDR bytes) in stamp order, recording order on ties.

    ``topics`` selects topics (all if None); ``start_ns`` skips earlier messages.
    """
    reader = _open(path)
    try:
        wanted = None if topics is None else set(topics)
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if not conns:
            return
        for conn, stamp, data in reader.messages(connections=conns, start=start_ns):
            yield conn.topic, conn.msgtype, stamp, bytes(data)
    finally:
        reader.close()


def messages(path, topics: Optional[Iterable[str]] = None) -> Iterator[Tuple[str, int, object]]:
    """
    Yield (topic, stamp ns, message), messages decoded by the rosbags type store.

    The messages are rosbags dataclasses with the ROS field names (``msg.position``,
    ``msg.header.stamp.sec``); no rclpy needed.
    """
    store = get_typestore(Stores.ROS2_JAZZY)
    for topic, msgtype, stamp, data in raw_messages(path, topics):
        yield topic, stamp, store.deserialize_cdr(data, msgtype)


def counts(path) -> Dict[str, int]:
    """Count the messages per topic in the storage file (not taken from metadata)."""
    out: Dict[str, int] = dict.fromkeys(bag_info(path).topics, 0)
    for topic, _, _, _ in raw_messages(path):
        out[topic] += 1
    return out
