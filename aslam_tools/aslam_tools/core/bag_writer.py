"""rosbag2 bag writer: MCAP storage, metadata.yaml version 9, split by size or duration.

A bag is a directory ``NAME/`` holding ``NAME_0.mcap``, ``NAME_1.mcap``, ... and
``metadata.yaml``, as ``ros2 bag record -s mcap`` (Jazzy) writes it. Every MCAP file is
self-contained: profile ``ros2``, ``ros2msg`` schemas, ``cdr`` channels whose metadata holds
``offered_qos_profiles`` (YAML string) and ``topic_type_hash``, chunk CRCs, and a ``rosbag2``
metadata record with the serialized bag metadata (rosbag2's MCAP plugin reads the format version
from it).

Crash safety: the open chunk is written out and the file flushed to the OS whenever it holds
``chunk_size`` bytes (never more) and at least every ``flush_period_s`` (``tick()`` does it when
no message comes), so a SIGKILL loses only what arrived since the last flush. metadata.yaml is
written when the bag opens and rewritten (atomically) after a flush at most every
METADATA_PERIOD_S and at every file close, so it describes what is on disk (its counts may
lag the last flushes by up to that period; readers count the messages themselves). Such a
bag lacks the last file's footer and summary: aslam_slam.datasets.rosbag reads it,
``reindex`` completes it.
"""

from dataclasses import dataclass
import os
import pathlib
import time

from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
import yaml

from . import qos_yaml
from .schemas import MessageDefinition

VERSION = 9
LIBRARY = 'aslam_tools'
_RECORD_OVERHEAD = 31        # opcode + length + channel, sequence, log and publish time
METADATA_PERIOD_S = 1.0      # periodic metadata.yaml rewrites at most this often
_DUMPER = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)   # libyaml: a rewrite costs ~1 ms


class BagWriterError(RuntimeError):
    """The bag cannot be created or written (bad path, unknown topic, closed writer)."""


@dataclass
class TopicRecord:
    """A topic as stored in the bag metadata."""

    name: str
    type_name: str
    definition: MessageDefinition
    offered_qos: tuple
    message_count: int = 0

    def metadata(self):
        return {'topic_metadata': {
            'name': self.name,
            'type': self.type_name,
            'serialization_format': 'cdr',
            'offered_qos_profiles': [qos_yaml.to_dict(p) for p in self.offered_qos],
            'type_description_hash': self.definition.type_hash,
        }, 'message_count': self.message_count}


@dataclass
class FileRecord:
    """One storage file: its name, message count and time span (ns)."""

    path: str
    start_ns: int = 2**63 - 1
    end_ns: int = 0
    message_count: int = 0

    def metadata(self):
        start = self.start_ns if self.message_count else 0
        return {'path': self.path,
                'starting_time': {'nanoseconds_since_epoch': start},
                'duration': {'nanoseconds': max(0, self.end_ns - start)
                             if self.message_count else 0},
                'message_count': self.message_count}


class BagWriter:
    """Write CDR messages into a new rosbag2 MCAP bag directory.

    max_bag_size_bytes / max_bag_duration_ns: start a new file once the current one holds this
    many bytes of records or spans this much log time (0 = never split). flush_period_s: write
    the open chunk out at least this often (0 = only when it reaches chunk_size bytes).
    """

    def __init__(self, path, *, max_bag_size_bytes=0, max_bag_duration_ns=0,
                 compression='zstd', chunk_size=1 << 20, custom_data=None, ros_distro='jazzy',
                 flush_period_s=0.5):
        self.path = pathlib.Path(path)
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise BagWriterError(f'output bag {self.path} already exists and is not empty')
        if max_bag_size_bytes < 0 or max_bag_duration_ns < 0:
            raise BagWriterError('split limits must be >= 0')
        if flush_period_s < 0:
            raise BagWriterError('flush period must be >= 0')
        if compression not in ('zstd', 'lz4', 'none'):
            raise BagWriterError(f'unknown compression {compression!r} (zstd, lz4, none)')
        self.path.mkdir(parents=True, exist_ok=True)
        self.max_bag_size_bytes = int(max_bag_size_bytes)
        self.max_bag_duration_ns = int(max_bag_duration_ns)
        self._compression = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                             'none': CompressionType.NONE}[compression]
        self._chunk_size = int(chunk_size)
        self.custom_data = dict(custom_data or {})
        self.ros_distro = ros_distro
        self.topics = {}
        self.files = []
        self._file = None
        self._mcap = None
        self._channels = {}
        self._sequence = {}
        self._file_bytes = 0
        self.flush_period_s = float(flush_period_s)
        self._pending_bytes = 0           # message bytes in the open chunk (not yet on disk)
        self._pending_messages = 0
        self._last_flush = self._last_metadata = time.monotonic()
        self.flushes = 0
        self.closed = False
        self._open_file()
        self.write_metadata()

    # -- topics and messages -------------------------------------------------------------
    def add_topic(self, name, type_name, definition, offered_qos=()):
        """Declare a topic (idempotent); definition is a schemas.MessageDefinition."""
        self._check_open()
        if name in self.topics:
            return
        self.topics[name] = TopicRecord(name, type_name, definition, tuple(offered_qos))
        self._register(self.topics[name])
        self.flush()                      # metadata.yaml then counts only what is on disk
        self.write_metadata()

    def write(self, topic, log_time_ns, data, publish_time_ns=None):
        """Append one serialized message; splits to a new file first when a limit is reached."""
        self._check_open()
        record = self.topics.get(topic)
        if record is None:
            raise BagWriterError(f'topic {topic!r} was not added to the bag')
        log_time_ns = int(log_time_ns)
        current = self.files[-1]
        if current.message_count and self._split_due(current, log_time_ns, len(data)):
            self._close_file()
            self._open_file()
            self.write_metadata()
            current = self.files[-1]
        size = len(data) + _RECORD_OVERHEAD
        if self._pending_messages and self._pending_bytes + size > self._chunk_size:
            self.flush()                  # chunks stay within chunk_size (one big message aside)
        seq = self._sequence.get(topic, 0)
        self._sequence[topic] = seq + 1
        self._mcap.add_message(self._channels[topic], log_time=log_time_ns, data=bytes(data),
                               publish_time=int(publish_time_ns if publish_time_ns is not None
                                                else log_time_ns), sequence=seq & 0xFFFFFFFF)
        self._file_bytes += size
        self._pending_bytes += size
        self._pending_messages += 1
        record.message_count += 1
        current.message_count += 1
        current.start_ns = min(current.start_ns, log_time_ns)
        current.end_ns = max(current.end_ns, log_time_ns)
        self.tick()

    def tick(self, now_s=None):
        """Flush if the open chunk is older than flush_period_s; return True if it flushed."""
        if not self.flush_period_s or not self._pending_messages or self.closed:
            return False
        now_s = time.monotonic() if now_s is None else now_s
        if now_s - self._last_flush < self.flush_period_s:
            return False
        self.flush()
        return True

    def flush(self):
        """Write the open chunk and its index to the file, hand it to the OS, update metadata.

        A process killed after this returns loses none of these messages (a power cut can:
        only close() fsyncs).
        """
        self._check_open()
        self._last_flush = time.monotonic()
        if not self._pending_messages:
            return
        self._mcap.flush()            # finalizes the chunk and flushes the Python buffer
        self._pending_bytes = self._pending_messages = 0
        self.flushes += 1
        if self._last_flush - self._last_metadata >= METADATA_PERIOD_S:
            self.write_metadata()

    @property
    def message_count(self):
        return sum(f.message_count for f in self.files)

    def close(self):
        """Finish the open file and write metadata.yaml; safe to call twice."""
        if self.closed:
            return
        self._close_file()
        self.closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- internals -----------------------------------------------------------------------
    def _check_open(self):
        if self.closed:
            raise BagWriterError('bag writer is closed')

    def _split_due(self, current, log_time_ns, size):
        if self.max_bag_size_bytes and \
                self._file_bytes + size + _RECORD_OVERHEAD > self.max_bag_size_bytes:
            return True
        return bool(self.max_bag_duration_ns
                    and log_time_ns - current.start_ns >= self.max_bag_duration_ns)

    def _open_file(self):
        name = f'{self.path.name}_{len(self.files)}.mcap'
        self._file = open(self.path / name, 'wb')
        self._mcap = McapWriter(self._file, chunk_size=self._chunk_size,
                                compression=self._compression, enable_crcs=True)
        self._mcap.start(profile='ros2', library=LIBRARY)
        self._file.flush()                # a file killed now is a (readable) empty MCAP
        self.files.append(FileRecord(name))
        self._channels = {}
        self._file_bytes = 0
        self._pending_bytes = self._pending_messages = 0
        for record in self.topics.values():
            self._register(record)

    def _register(self, record):
        definition = record.definition
        schema_id = self._mcap.register_schema(
            name=record.type_name, encoding=definition.encoding or 'ros2msg',
            data=definition.text.encode('utf-8'))
        self._channels[record.name] = self._mcap.register_channel(
            topic=record.name, message_encoding='cdr', schema_id=schema_id,
            metadata={'offered_qos_profiles': qos_yaml.dump_profiles(record.offered_qos),
                      'topic_type_hash': definition.type_hash})

    def _close_file(self):
        if self._mcap is None:
            return
        self._mcap.add_metadata('rosbag2', {
            'serialized_metadata': yaml.safe_dump(self.metadata(), sort_keys=False)})
        self._mcap.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        self._mcap = None
        self._file = None
        self.write_metadata()

    def metadata(self):
        """Return the bag metadata mapping (the content under rosbag2_bagfile_information)."""
        return bag_metadata(self.topics.values(), self.files, self.custom_data, self.ros_distro)

    def write_metadata(self):
        """Write metadata.yaml atomically (tmp + rename)."""
        self._last_metadata = time.monotonic()
        write_metadata_yaml(self.path, self.metadata())


def bag_metadata(topics, files, custom_data=None, ros_distro='jazzy'):
    """Return rosbag2_bagfile_information (v9) for TopicRecords and FileRecords."""
    files = list(files)
    counted = [f for f in files if f.message_count]
    start = min((f.start_ns for f in counted), default=0)
    end = max((f.end_ns for f in counted), default=0)
    return {
        'version': VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': max(0, end - start)},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(f.message_count for f in files),
        'topics_with_message_count': [t.metadata() for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f.path for f in files],
        'files': [f.metadata() for f in files],
        'custom_data': custom_data or None,
        'ros_distro': ros_distro,
    }


def write_metadata_yaml(directory, metadata):
    """Write directory/metadata.yaml atomically (tmp + rename)."""
    text = yaml.dump({'rosbag2_bagfile_information': metadata}, Dumper=_DUMPER,
                     sort_keys=False)
    tmp = pathlib.Path(directory) / 'metadata.yaml.tmp'
    tmp.write_text(text, encoding='utf-8')
    os.replace(tmp, pathlib.Path(directory) / 'metadata.yaml')
