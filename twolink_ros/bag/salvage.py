"""
Read a bag's storage file record by record, up to any damage (the one cut-bag reader).

A recorder killed (SIGKILL, power loss of the process) or stopped by a full disk leaves
an MCAP file without its summary section and footer, possibly ending in a record cut
short, or a sqlite3 file without its metadata row; neither has a metadata.yaml. rosbags'
Reader and the mcap package's SeekingReader need those. ``Salvage`` reads what the file
holds without them: for MCAP its own parser of the records (schemas, channels and
messages, in chunks or not) from the start until the data section ends or a record is
incomplete; for sqlite3 the topics and messages tables. Used by ``twolink bag
reindex`` (bag/reindex.py) and by ``twolink report`` on cut bags (analysis/bag_series).
No rclpy here.
"""

from dataclasses import dataclass
import mmap
from pathlib import Path
import sqlite3
import struct
from typing import Dict, Iterable, Iterator, Optional, Tuple

from twolink_ros.core.errors import ConfigError

MAGIC = b'\x89MCAP0\r\n'
# MCAP opcodes (https://mcap.dev/spec) this reader needs.
SCHEMA, CHANNEL, MESSAGE, CHUNK, DATA_END, FOOTER = 0x03, 0x04, 0x05, 0x06, 0x0F, 0x02
_U16, _U32, _U64 = struct.Struct('<H'), struct.Struct('<I'), struct.Struct('<Q')


@dataclass(frozen=True)
class Channel:
    """
    One recorded (topic, type): what a writer needs to write it again.

    ``msgdef`` is the message definition ('' if unknown) in ``encoding`` ('ros2msg',
    'ros2idl' or ''), ``qos`` the offered_qos_profiles as stored (YAML text, '' if
    none), ``type_hash`` the RIHS01 hash if the file holds it ('' otherwise).
    """

    topic: str
    msgtype: str
    msgdef: str = ''
    encoding: str = ''
    qos: str = ''
    type_hash: str = ''
    serialization_format: str = 'cdr'


class _Cut(Exception):
    """A record extends past the end of the file (or of its chunk)."""

    def __init__(self, offset: int, opcode: int):
        super().__init__(offset, opcode)
        self.offset = offset
        self.opcode = opcode


def storage_files(path: Path):
    """Return the .mcap and .db3 files of a bag folder (or [path] for a file), sorted."""
    path = Path(path)
    if path.is_file():
        return [path]
    return sorted(list(path.glob('*.mcap')) + list(path.glob('*.db3')))


class Salvage:
    """
    The messages of one storage file (.mcap or .db3), read up to any damage.

    ``messages()`` yields (Channel, log time ns, bytes) in file order (recording order);
    once it is exhausted, ``counts`` holds the messages read per topic, ``complete``
    tells whether the file ended as a closed file does (MCAP: data end record or footer
    reached), ``lost`` says in words what could not be read ('' if nothing) and
    ``lost_bytes`` how many bytes of the file that was. A file that is no bag at all
    raises ConfigError. ``writable`` (sqlite3) lets SQLite roll back an interrupted
    transaction (a hot journal) instead of refusing a read-only open.
    """

    def __init__(self, file, writable: bool = False):
        self.file = Path(file)
        if self.file.suffix not in ('.mcap', '.db3'):
            raise ConfigError(f'{self.file}: not an .mcap or .db3 storage file')
        self.storage = 'mcap' if self.file.suffix == '.mcap' else 'sqlite3'
        self.writable = writable
        self.counts: Dict[str, int] = {}
        self.channels: Dict[int, Channel] = {}
        self.complete = False
        self.lost = ''
        self.lost_bytes = 0

    @property
    def total(self) -> int:
        """Return the number of messages read so far."""
        return sum(self.counts.values())

    def messages(self, topics: Optional[Iterable[str]] = None
                 ) -> Iterator[Tuple[Channel, int, bytes]]:
        """Yield (channel, log time ns, CDR bytes) of ``topics`` (all if None)."""
        self.counts.clear()
        wanted = None if topics is None else set(topics)
        reader = self._mcap if self.storage == 'mcap' else self._sqlite
        for channel, stamp, data in reader():
            self.counts[channel.topic] = self.counts.get(channel.topic, 0) + 1
            if wanted is None or channel.topic in wanted:
                yield channel, stamp, data

    # -- MCAP ---------------------------------------------------------------------------

    def _mcap(self):
        size = self.file.stat().st_size
        if size < len(MAGIC):
            raise ConfigError(f'{self.file}: {size} bytes, not an MCAP file')
        with self.file.open('rb') as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as buf:
            if buf[:len(MAGIC)] != MAGIC:
                raise ConfigError(f'{self.file}: not an MCAP file (bad magic)')
            schemas: Dict[int, Tuple[str, str, str]] = {}
            try:
                for op, start, end in _records(buf, len(MAGIC), size):
                    if op in (DATA_END, FOOTER):
                        self.complete = True
                        return
                    if op == CHUNK:
                        yield from self._chunk(buf, start, end, schemas)
                    else:
                        yield from self._record(buf, op, start, end, schemas)
            except _Cut as cut:
                self.lost_bytes = size - cut.offset
                what = 'a chunk of messages' if cut.opcode == CHUNK else \
                    'a message' if cut.opcode == MESSAGE else 'an index record (no message)'
                self.lost = (f'the last {self.lost_bytes} bytes of {self.file.name}: '
                             f'{what} cut short')
            # Else the file ends between two records: nothing lost, only the summary.

    def _record(self, buf, op, start, end, schemas):
        if op == SCHEMA:
            sid = _U16.unpack_from(buf, start)[0]
            name, pos = _string(buf, start + 2)
            encoding, pos = _string(buf, pos)
            data, _ = _bytes(buf, pos)
            schemas[sid] = (name, encoding, data.decode('utf-8', 'replace'))
        elif op == CHANNEL:
            cid, sid = _U16.unpack_from(buf, start)[0], _U16.unpack_from(buf, start + 2)[0]
            topic, pos = _string(buf, start + 4)
            encoding, pos = _string(buf, pos)
            meta = _map(buf, pos)
            name, schema_encoding, msgdef = schemas.get(sid, ('', '', ''))
            self.channels[cid] = Channel(topic, name, msgdef, schema_encoding,
                                         meta.get('offered_qos_profiles', ''),
                                         meta.get('type_description_hash', ''), encoding)
        elif op == MESSAGE:
            cid = _U16.unpack_from(buf, start)[0]
            channel = self.channels.get(cid)
            if channel is not None:
                stamp = _U64.unpack_from(buf, start + 6)[0]
                yield channel, stamp, bytes(buf[start + 22:end])

    def _chunk(self, buf, start, end, schemas):
        pos = start + 8 + 8 + 8 + 4  # start, end time, uncompressed size, crc
        usize = _U64.unpack_from(buf, start + 16)[0]
        compression, pos = _string(buf, pos)
        length = _U64.unpack_from(buf, pos)[0]
        pos += 8
        if compression:
            from rosbags.rosbag2.storage_mcap import DECOMPRESSORS
            data = DECOMPRESSORS[compression](bytes(buf[pos:pos + length]), usize)
            inner, first, last = data, 0, len(data)
        else:
            inner, first, last = buf, pos, pos + length
        # A complete chunk record holds complete records: a cut one cannot be reached.
        for op, rstart, rend in _records(inner, first, last):
            yield from self._record(inner, op, rstart, rend, schemas)

    # -- sqlite3 ------------------------------------------------------------------------

    def _sqlite(self):
        # Read-only, a hot journal (a transaction the kill interrupted) cannot be rolled
        # back: then read the file as it is (immutable), committed pages and all.
        modes = ['rw'] if self.writable else ['ro', 'ro&immutable=1']
        for mode in modes:
            try:
                con = sqlite3.connect(f'file:{self.file}?mode={mode}', uri=True)
                tables = {r[0] for r in con.execute(
                    'SELECT name FROM sqlite_master WHERE type = ?', ('table',))}
                break
            except sqlite3.Error as err:
                error = err
        else:
            raise ConfigError(f'{self.file}: not a readable sqlite3 bag ({error})')
        try:
            if not {'topics', 'messages'} <= tables:
                raise ConfigError(f'{self.file}: no topics/messages table: not a rosbag2 db')
            columns = {r[1] for r in con.execute('PRAGMA table_info(topics)')}
            hashes = 'type_description_hash' if 'type_description_hash' in columns else "''"
            defs = {}
            if 'message_definitions' in tables:
                defs = {t: (e, d) for t, e, d in con.execute(
                    'SELECT topic_type, encoding, encoded_message_definition '
                    'FROM message_definitions')}
            for tid, name, msgtype, fmt, qos, digest in con.execute(
                    'SELECT id, name, type, serialization_format, offered_qos_profiles, '
                    f'{hashes} FROM topics'):
                encoding, msgdef = defs.get(msgtype, ('', ''))
                self.channels[tid] = Channel(name, msgtype, msgdef, encoding, qos or '',
                                             digest or '', fmt or 'cdr')
            try:
                for tid, stamp, data in con.execute(
                        'SELECT topic_id, timestamp, data FROM messages ORDER BY id'):
                    channel = self.channels.get(tid)
                    if channel is not None:
                        yield channel, int(stamp), bytes(data)
            except sqlite3.DatabaseError as err:  # a damaged page: keep what came before
                self.lost = f'{self.file.name}: reading stopped ({err})'
                return
            # The metadata row is written at close; what was not committed is gone
            # without a trace (rolled back), at most one flush interval of writing.
            self.complete = 'metadata' in tables and bool(
                con.execute('SELECT COUNT(*) FROM metadata').fetchone()[0])
            if not self.complete:
                self.lost = ('what was not committed, if anything (rolled back, not '
                             "countable: at most the recorder's last flush_interval)")
        finally:
            con.close()


def _records(buf, pos: int, end: int):
    """Yield (opcode, body start, body end) of the records in buf[pos:end]."""
    while pos < end:
        if pos + 9 > end:
            raise _Cut(pos, buf[pos])
        op = buf[pos]
        length = _U64.unpack_from(buf, pos + 1)[0]
        body = pos + 9
        if body + length > end:
            raise _Cut(pos, op)
        yield op, body, body + length
        pos = body + length


def _string(buf, pos: int) -> Tuple[str, int]:
    n = _U32.unpack_from(buf, pos)[0]
    return bytes(buf[pos + 4:pos + 4 + n]).decode('utf-8', 'replace'), pos + 4 + n


def _bytes(buf, pos: int) -> Tuple[bytes, int]:
    n = _U32.unpack_from(buf, pos)[0]
    return bytes(buf[pos + 4:pos + 4 + n]), pos + 4 + n


def _map(buf, pos: int) -> Dict[str, str]:
    n = _U32.unpack_from(buf, pos)[0]
    out, pos, end = {}, pos + 4, pos + 4 + n
    while pos < end:
        key, pos = _string(buf, pos)
        out[key], pos = _string(buf, pos)
    return out
