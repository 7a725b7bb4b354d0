"""Read MCAP files that have no footer or summary: a recorder killed mid-run.

The scan walks the records on disk, chunk by chunk (each chunk decompressed and its CRC
checked), and stops at the first record that is cut short or damaged; everything before it is
readable. ``SalvagedBag`` offers the part of rosbags' AnyReader the project uses (topics,
connections, messages, deserialize, start/end time, message count), so readers need no second
code path. Only a file's own bytes are trusted: lengths are checked before use, chunk sizes are
bounded, so random or damaged input ends the scan instead of raising or hanging.
"""

import functools
import heapq
import io
import math
import mmap
import pathlib
import struct
import zlib

MCAP_MAGIC = b'\x89MCAP0\r\n'
MAX_CHUNK_BYTES = 1 << 30          # refuse to inflate a (damaged) chunk header claiming more
_OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_DATA_END = 2, 3, 4, 5, 6, 0x0F
_FOOTER = b'\x02\x14' + b'\x00' * 7    # opcode 2, length 20


class BagError(ValueError):
    """Not a bag, or a bag too damaged to read; the message names the path."""


def mcap_is_complete(path):
    """Return True if an MCAP file ends with a footer and the closing magic."""
    try:
        with open(path, 'rb') as f:
            f.seek(0, 2)
            size = f.tell()
            if size < 2 * len(MCAP_MAGIC) + 37:
                return False
            f.seek(size - 37)
            tail = f.read(37)
    except OSError:
        return False
    return tail[-8:] == MCAP_MAGIC and tail[:9] == _FOOTER


class _DamagedRecordError(BagError):
    """A record that cannot be parsed: where the readable part of a file ends."""


class _Fields:
    """Little-endian MCAP field reader over one record's bytes."""

    def __init__(self, data):
        self.data, self.pos = data, 0

    def take(self, n):
        if n < 0 or self.pos + n > len(self.data):
            raise _DamagedRecordError('field runs past its record')
        out = self.data[self.pos:self.pos + n]
        self.pos += n
        return out

    def uint(self, fmt):
        return struct.unpack('<' + fmt, self.take(struct.calcsize(fmt)))[0]

    def string(self):
        try:
            return bytes(self.take(self.uint('I'))).decode('utf-8')
        except UnicodeDecodeError as exc:
            raise _DamagedRecordError('string is not UTF-8') from exc

    def bytes_field(self, length_fmt='I'):
        return bytes(self.take(self.uint(length_fmt)))

    def string_map(self):
        sub = _Fields(self.take(self.uint('I')))
        out = {}
        while sub.pos < len(sub.data):
            key = sub.string()
            out[key] = sub.string()
        return out


def _records(data, start, end):
    """Yield (opcode, record offset, body) of the records in data[start:end]; stop if cut."""
    pos = start
    while pos < end:
        if pos + 9 > end:
            raise _DamagedRecordError(f'record header cut at byte {pos}')
        opcode, length = struct.unpack_from('<BQ', data, pos)
        if length > end - pos - 9:
            raise _DamagedRecordError(f'record at byte {pos} is truncated')
        yield opcode, pos, data[pos + 9:pos + 9 + length]
        pos += 9 + length


def _inflate(compression, data, size, crc):
    if size > MAX_CHUNK_BYTES:
        raise _DamagedRecordError(f'chunk claims {size} bytes')
    try:
        if compression == '':
            raw = bytes(data)
        elif compression == 'zstd':
            import zstandard
            raw = zstandard.ZstdDecompressor().stream_reader(io.BytesIO(data)).read(size + 1)
        elif compression == 'lz4':
            import lz4.frame
            raw = lz4.frame.LZ4FrameFile(io.BytesIO(data)).read(size + 1)
        else:
            raise _DamagedRecordError(f'unknown chunk compression {compression!r}')
    except _DamagedRecordError:
        raise
    except Exception as exc:  # noqa: BLE001 - zstd/lz4 raise assorted types on bad data
        raise _DamagedRecordError(f'chunk does not decompress ({exc})') from exc
    if len(raw) != size or (crc and zlib.crc32(raw) != crc):
        raise _DamagedRecordError('chunk CRC or size mismatch')
    return raw


def _message_head(body):
    if len(body) < 22:
        raise _DamagedRecordError('message record too short')
    channel_id, _seq, log_time = struct.unpack_from('<HIQ', body, 0)
    return channel_id, log_time


class _Source:
    """One chunk (or one unchunked message) of a file: where it is and what it holds."""

    __slots__ = ('file', 'offset', 'length', 'start_ns', 'end_ns', 'channels')

    def __init__(self, file, offset, length, start_ns, end_ns, channels):
        self.file, self.offset, self.length = file, offset, length
        self.start_ns, self.end_ns = start_ns, end_ns
        self.channels = channels          # {channel id: message count}

    @property
    def count(self):
        return sum(self.channels.values())


class SalvagedFile:
    """What the scan of one MCAP file found: messages readable, and where and why it stopped."""

    def __init__(self, path):
        self.path = pathlib.Path(path)
        self.complete = mcap_is_complete(path)
        self.message_count = 0
        self.readable_bytes = 0
        self.size = 0
        self.skipped_chunks = 0
        self.problem = ''


class SalvagedBag:
    """Read MCAP files without using their summaries, as far as their records are intact.

    Offers the subset of rosbags' AnyReader the project uses. Messages come in log-time order
    (chunks are merged by their time ranges, as rosbags does).
    """

    def __init__(self, paths):
        self.paths = [pathlib.Path(p) for p in paths]
        self.files = []
        self.connections = []
        self._sources = []
        self._channels = {}           # (file index, channel id) -> Connection
        self._data = []
        self._schema_tables = {}          # file index -> {schema id: (name, encoding, text)}
        self.raw_channels = {}            # connection id -> (schema (name, encoding, text)
        #                                   or None, channel metadata {str: str})
        self.typestore = None             # from the bag's schemas, once scanned
        for index, path in enumerate(self.paths):
            self.files.append(self._scan(index, path))
        self._register_types()

    # -- AnyReader interface ---------------------------------------------------------------
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def open(self):
        """Do nothing: the files were scanned (and mapped) when the reader was made."""

    def close(self):
        for data in self._data:
            if isinstance(data, mmap.mmap):
                try:
                    data.close()
                except BufferError:       # a message view still alive: the GC unmaps it
                    pass
        self._data = [b''] * len(self._data)

    @property
    def message_count(self):
        return sum(s.count for s in self._sources)

    @property
    def start_time(self):
        return min((s.start_ns for s in self._sources), default=2**63 - 1)

    @property
    def end_time(self):
        """Nanoseconds after the last message (as AnyReader)."""
        return max((s.end_ns + 1 for s in self._sources), default=0)

    @property
    def duration(self):
        return self.end_time - self.start_time if self._sources else 0

    @property
    def topics(self):
        from rosbags.interfaces import TopicInfo

        out = {}
        for conn in self.connections:
            known = out.get(conn.topic)
            if known is None:
                out[conn.topic] = TopicInfo(conn.msgtype, conn.msgdef, conn.msgcount, [conn])
            else:
                out[conn.topic] = known._replace(msgcount=known.msgcount + conn.msgcount,
                                                 connections=known.connections + [conn])
        return out

    def deserialize(self, rawdata, typ):
        store = self.typestore if typ in self.typestore.fielddefs else _jazzy()
        try:
            return store.deserialize_cdr(rawdata, typ)
        except Exception as exc:  # noqa: BLE001 - SerdeError, struct/index errors on bad bytes
            raise BagError(f'cannot decode a {typ} message: {exc}') from exc

    def messages(self, connections=(), start=None, stop=None, files=None):
        """Yield (connection, log time ns, raw CDR) in log-time order."""
        ids = {c.id for c in connections if c.owner is self} if connections else None
        keys = {k for k, c in self._channels.items() if ids is None or c.id in ids}
        lo = -math.inf if start is None else start
        hi = math.inf if stop is None else stop
        sources = [s for s in self._sources
                   if (files is None or s.file in files) and s.end_ns >= lo and s.start_ns < hi
                   and any((s.file, ch) in keys for ch in s.channels)]
        streams = [self._source_messages(i, s, keys, lo, hi) for i, s in enumerate(sources)]
        for t_ns, _, _, conn, data in heapq.merge(*streams):
            if conn is not None:
                yield conn, t_ns, data

    # -- scanning --------------------------------------------------------------------------
    def _scan(self, index, path):
        info = SalvagedFile(path)
        try:
            with open(path, 'rb') as f:
                size = f.seek(0, 2)
                data = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) if size else b''
        except (OSError, ValueError) as exc:
            info.problem = f'unreadable ({exc})'
            self._data.append(b'')
            return info
        self._data.append(data)
        info.size = len(data)
        if not data:
            info.problem = 'empty file'
            return info
        view = memoryview(data)
        end = len(data)
        if info.complete:
            end -= len(MCAP_MAGIC)
        pos = len(MCAP_MAGIC)
        if data[:len(MCAP_MAGIC)] != MCAP_MAGIC:
            info.problem = 'not an MCAP file'
            return info
        info.readable_bytes = pos
        try:
            for opcode, offset, body in _records(view, pos, end):
                if opcode in (_OP_DATA_END, _OP_FOOTER):
                    info.readable_bytes = offset
                    break
                if opcode == _OP_CHUNK:
                    try:
                        self._chunk(index, info, offset, body)
                    except _DamagedRecordError as exc:    # framing intact: skip this chunk
                        info.skipped_chunks += 1
                        info.problem = f'{info.skipped_chunks} damaged chunk(s) skipped ({exc})'
                elif opcode == _OP_MESSAGE:
                    channel_id, log_time = _message_head(body)
                    self._sources.append(_Source(index, offset, 9 + len(body), log_time,
                                                 log_time, {channel_id: 1}))
                    info.message_count += 1
                else:
                    self._meta_record(index, opcode, body)
                info.readable_bytes = offset + 9 + len(body)
        except _DamagedRecordError as exc:
            info.problem = '; '.join(filter(None, (info.problem, str(exc))))
        return info

    def _chunk(self, index, info, offset, body):
        fields = _Fields(body)
        fields.take(16)                      # time range: recomputed from the messages
        size, crc = fields.uint('Q'), fields.uint('I')
        compression = fields.string()
        raw = _inflate(compression, fields.bytes_field('Q'), size, crc)
        channels, times = {}, []
        schemas_and_channels = []
        for opcode, _, inner in _records(raw, 0, len(raw)):
            if opcode == _OP_MESSAGE:
                channel_id, log_time = _message_head(inner)
                channels[channel_id] = channels.get(channel_id, 0) + 1
                times.append(log_time)
            elif opcode in (_OP_SCHEMA, _OP_CHANNEL):
                schemas_and_channels.append((opcode, bytes(inner)))
        for opcode, inner in schemas_and_channels:   # only once the whole chunk is good
            self._meta_record(index, opcode, inner)
        if times:
            self._sources.append(_Source(index, offset, 9 + len(body), min(times), max(times),
                                         channels))
            info.message_count += len(times)

    def _meta_record(self, index, opcode, body):
        if opcode == _OP_SCHEMA:
            fields = _Fields(body)
            schema_id = fields.uint('H')
            self._schemas(index)[schema_id] = (fields.string(), fields.string(),
                                               fields.bytes_field())
        elif opcode == _OP_CHANNEL:
            fields = _Fields(body)
            channel_id, schema_id = fields.uint('H'), fields.uint('H')
            topic, encoding, metadata = fields.string(), fields.string(), fields.string_map()
            if (index, channel_id) not in self._channels:
                self._add_connection(index, channel_id, topic, encoding, metadata,
                                     self._schemas(index).get(schema_id))

    def _schemas(self, index):
        return self._schema_tables.setdefault(index, {})

    def _add_connection(self, index, channel_id, topic, encoding, metadata, schema):
        from rosbags.interfaces import (
            Connection,
            ConnectionExtRosbag2,
            MessageDefinition,
            MessageDefinitionFormat,
        )

        formats = {'ros2msg': MessageDefinitionFormat.MSG, 'ros2idl': MessageDefinitionFormat.IDL,
                   'omgidl': MessageDefinitionFormat.IDL}
        if schema is None:
            msgtype, msgdef = '', MessageDefinition(MessageDefinitionFormat.NONE, '')
        else:
            name, schema_encoding, text = schema
            msgtype = name
            fmt = formats.get(schema_encoding, MessageDefinitionFormat.NONE)
            msgdef = MessageDefinition(fmt, text.decode('utf-8', 'replace')
                                       if fmt != MessageDefinitionFormat.NONE else '')
        conn = Connection(len(self.connections) + 1, topic, msgtype, msgdef,
                          metadata.get('topic_type_hash', ''), 0,
                          ConnectionExtRosbag2(encoding, _qos(metadata)), self)
        self.connections.append(conn)
        self._channels[(index, channel_id)] = conn
        self.raw_channels[conn.id] = (schema, metadata)

    def _register_types(self):
        counts = {}
        for source in self._sources:
            for channel_id, n in source.channels.items():
                counts[(source.file, channel_id)] = counts.get((source.file, channel_id), 0) + n
        for key, conn in list(self._channels.items()):
            updated = conn._replace(msgcount=counts.get(key, 0))
            self._channels[key] = updated
            self.connections[conn.id - 1] = updated
        definitions = {(c.msgtype, c.msgdef.format.name, c.msgdef.data) for c in self.connections}
        self.typestore = _typestore(tuple(sorted(definitions)))

    def records(self, file_index):
        """Yield (connection, log time, publish time, sequence, data) of one file, in order."""
        for source in self._sources:
            if source.file != file_index:
                continue
            for channel_id, log_time, publish_time, sequence, data in self._parse(source, True):
                yield (self._channels[(file_index, channel_id)], log_time, publish_time,
                       sequence, data)

    def _parse(self, source, full=False):
        """Return [(channel id, log time, data)] of a source, sorted by log time."""
        data = memoryview(self._data[source.file])
        body = data[source.offset + 9:source.offset + source.length]
        if data[source.offset] == _OP_MESSAGE:
            records = [(_OP_MESSAGE, 0, body)]
        else:
            fields = _Fields(body)
            fields.take(24)
            crc = fields.uint('I')
            size = struct.unpack_from('<Q', body, 16)[0]
            compression = fields.string()
            raw = _inflate(compression, fields.bytes_field('Q'), size, crc)
            records = _records(memoryview(raw), 0, len(raw))
        out = []
        for opcode, _, inner in records:
            if opcode == _OP_MESSAGE:
                channel_id, log_time = _message_head(inner)
                if full:
                    sequence, _, publish_time = struct.unpack_from('<IQQ', inner, 2)
                    out.append((channel_id, log_time, publish_time, sequence,
                                bytes(inner[22:])))
                else:
                    out.append((channel_id, log_time, bytes(inner[22:])))
        out.sort(key=lambda m: m[1])
        return out

    def _source_messages(self, order, source, keys, lo, hi):
        yield source.start_ns, order, -1, None, None     # decompress only when due (merge)
        for i, (channel_id, t_ns, data) in enumerate(self._parse(source)):
            if lo <= t_ns < hi and (source.file, channel_id) in keys:
                yield t_ns, order, i, self._channels[(source.file, channel_id)], data

    # -- reporting -------------------------------------------------------------------------
    def note(self, path):
        """One line: how many messages were recovered and which files were cut short."""
        cut = [f for f in self.files if not f.complete or f.problem]
        parts = []
        for f in cut:
            lost = f.size - f.readable_bytes
            why = f.problem or 'no footer'
            parts.append(f'{f.path.name}: {why}, {lost} trailing bytes unread'
                         if lost else f'{f.path.name}: {why}')
        return (f'bag {path} is incomplete (no MCAP footer/summary: recorder killed?): '
                f'recovered {self.message_count} messages from the intact chunks '
                f'[{"; ".join(parts)}]; `ros2 run aslam_tools reindex` repairs it')


@functools.lru_cache(maxsize=1)
def _jazzy():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


@functools.lru_cache(maxsize=32)
def _typestore(definitions):
    """Return a typestore of the bag's schemas ((type, format, text), ...), shared by bags.

    Parsing definitions and generating (de)serializers is most of the cost of opening a small
    bag; bags recorded by the same stack share it. A schema that does not parse is left out
    (its type then decodes with the Jazzy definitions, if it is a standard one).
    """
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    for msgtype, fmt, text in definitions:
        if not msgtype or msgtype in store.fielddefs:
            continue
        try:
            if fmt == 'MSG':
                found = get_types_from_msg(text, msgtype)
            elif fmt == 'IDL':
                found = get_types_from_idl(text)
            else:
                continue
            store.register(found)
        except Exception:  # noqa: BLE001, S112 - a damaged schema: leave it out
            continue
    return store


def _qos(metadata):
    return list(_qos_from_text(metadata.get('offered_qos_profiles', '')))


@functools.lru_cache(maxsize=256)
def _qos_from_text(text):
    from rosbags.rosbag2.metadata import parse_qos

    try:
        return tuple(parse_qos(text))
    except Exception:  # noqa: BLE001 - damaged QoS YAML: default QoS, as rosbag2 does
        return ()
