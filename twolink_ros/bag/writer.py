"""
Write a rosbag2 bag: MCAP + metadata version 9 (Jazzy's default) or sqlite3.

No rclpy here: messages arrive as serialized CDR bytes and go to the file unchanged.
"""

from pathlib import Path
import shutil
from typing import Dict, Optional, Sequence, Tuple

from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

from twolink_ros.core.errors import ConfigError

STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
VERSION = 9
# Files a bag folder may hold; overwrite only ever removes a folder made of these.
_BAG_SUFFIXES = ('.mcap', '.db3', '.db3-shm', '.db3-wal', '.db3-journal', '.zstd', '.yaml')


def is_bag_folder(path: Path) -> bool:
    """Tell whether ``path`` is a folder holding nothing but bag files (or nothing)."""
    if not path.is_dir():
        return False
    return all(p.is_file() and p.name.endswith(_BAG_SUFFIXES) for p in path.iterdir())


def prepare_output(path, overwrite: bool) -> Path:
    """
    Check that a bag can be written at ``path``; remove an old bag if ``overwrite``.

    Raises ConfigError (one line, naming the path) rather than replacing anything that
    is not a bag folder.
    """
    path = Path(path)
    if path.exists() or path.is_symlink():
        if not overwrite:
            raise ConfigError(f'bag folder {path} exists; set overwrite:=true to replace it')
        if not is_bag_folder(path) or path.is_symlink():
            raise ConfigError(f'{path} exists and is not a bag folder; not removing it')
        shutil.rmtree(path)
    if not path.parent.is_dir():
        raise ConfigError(f'bag folder {path}: parent folder {path.parent} does not exist')
    return path


class BagWriter:
    """
    A bag being recorded; one connection per (topic, type), added on first use.

    Parameters
    ----------
    path : folder of the new bag (must not exist; see ``prepare_output``).
    storage : 'mcap' (default, as Jazzy's ``ros2 bag record``) or 'sqlite3'.

    """

    def __init__(self, path, storage: str = 'mcap'):
        if storage not in STORAGES:
            raise ConfigError(f'storage: {storage!r} is not one of {sorted(STORAGES)}')
        self.path = Path(path)
        self.storage = storage
        self._typestore = get_typestore(Stores.ROS2_JAZZY)
        self._writer = Writer(self.path, version=VERSION, storage_plugin=STORAGES[storage])
        self._writer.open()
        # A map, not null: rosbag2's metadata reader expects custom_data to be a map.
        self._writer.set_custom_data('recorded_by', 'twolink_ros')
        self._connections: Dict[Tuple[str, str], Connection] = {}
        self.counts: Dict[str, int] = {}

    def connection(self, topic: str, msgtype: str, qos: Sequence[Qos] = (),
                   type_hash: Optional[str] = None) -> Connection:
        """
        Return the connection of ``topic`` with ``msgtype`` ('pkg/msg/Name'); add if new.

        ``qos`` goes to offered_qos_profiles. The message definition comes from the
        rosbags Jazzy type store; a type it lacks is written without definition, under
        the hash the graph reported (``type_hash``).
        """
        key = (topic, msgtype)
        conn = self._connections.get(key)
        if conn is None:
            if msgtype in self._typestore.fielddefs:
                conn = self._writer.add_connection(topic, msgtype, typestore=self._typestore,
                                                   offered_qos_profiles=list(qos))
            else:
                conn = self._writer.add_connection(topic, msgtype, msgdef='',
                                                   rihs01=type_hash or 'RIHS01_' + '0' * 64,
                                                   offered_qos_profiles=list(qos))
            self._connections[key] = conn
            self.counts.setdefault(topic, 0)
        return conn

    def write(self, conn: Connection, stamp_ns: int, data: bytes) -> None:
        """Append one serialized message received at ``stamp_ns``."""
        self._writer.write(conn, int(stamp_ns), data)
        self.counts[conn.topic] += 1

    @property
    def total(self) -> int:
        """Return the number of messages written so far."""
        return sum(self.counts.values())

    def close(self) -> None:
        """Finish the storage file and write metadata.yaml; the bag is then readable."""
        if self._writer is not None:
            writer, self._writer = self._writer, None
            writer.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
