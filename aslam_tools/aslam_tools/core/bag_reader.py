"""rosbag2 bag reader (MCAP or sqlite3 storage, metadata v1-v9, or a bare .mcap file).

A thin layer over aslam_slam.datasets.rosbag.open_bag (rosbags' conformant reader, or the
salvage scan of a bag whose last MCAP has no footer), with the small interface every recording
reader in the project shares: ``topics``, ``start_ns``/``end_ns``/``message_count`` and
``messages(topics)`` yielding raw CDR in log-time order. It reads bags from ``ros2 bag record``
(Jazzy: metadata v9 QoS lists, v8 QoS strings) and from our recorder alike. ``salvage_note`` is
'' for a complete bag, else one line saying what was recovered.
"""

from dataclasses import dataclass
import pathlib

from aslam_slam.datasets.rosbag import BagError, open_bag

from . import qos_yaml


class BagReaderError(RuntimeError):
    """The bag is missing, unreadable or uses a format we cannot replay."""


@dataclass(frozen=True)
class BagTopic:
    """A recorded topic: type, offered QoS profiles, message count and schema."""

    name: str
    type_name: str
    offered_qos: tuple
    message_count: int
    definition: str = ''
    encoding: str = ''


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: topic, receive (log) time in ns, CDR bytes."""

    topic: str
    log_time_ns: int
    data: bytes


_ENCODINGS = {'MSG': 'ros2msg', 'IDL': 'ros2idl'}


def _profiles(connection):
    ext = getattr(connection, 'ext', None)
    out = []
    for qos in getattr(ext, 'offered_qos_profiles', None) or ():
        out.append(qos_yaml.from_dict({
            'history': qos.history.value, 'depth': qos.depth,
            'reliability': qos.reliability.value, 'durability': qos.durability.value,
            'deadline': {'sec': qos.deadline.sec, 'nsec': qos.deadline.nsec},
            'lifespan': {'sec': qos.lifespan.sec, 'nsec': qos.lifespan.nsec},
            'liveliness': qos.liveliness.value,
            'liveliness_lease_duration': {'sec': qos.liveliness_lease_duration.sec,
                                          'nsec': qos.liveliness_lease_duration.nsec},
            'avoid_ros_namespace_conventions': qos.avoid_ros_namespace_conventions}))
    return tuple(out)


class BagReader:
    """Open a bag directory (or one .mcap/.db3 file) for reading; use as a context manager."""

    def __init__(self, path):
        self.path = pathlib.Path(path)
        try:
            self._reader, self.salvage_note = open_bag(self.path)
            self._reader.open()
        except BagError as exc:
            raise BagReaderError(str(exc)) from exc
        except Exception as exc:  # noqa: BLE001 - rosbags' assorted reader errors
            raise BagReaderError(f'cannot read bag {self.path}: {exc}') from exc
        self._connections = {}
        topics = {}
        for conn in self._reader.connections:
            self._connections.setdefault(conn.topic, []).append(conn)
            known = topics.get(conn.topic)
            count = conn.msgcount + (known.message_count if known else 0)
            topics[conn.topic] = BagTopic(
                conn.topic, conn.msgtype, _profiles(conn) or (known.offered_qos if known else ()),
                count, getattr(conn.msgdef, 'data', '') or '',
                _ENCODINGS.get(getattr(getattr(conn.msgdef, 'format', None), 'name', ''), ''))
        self.topics = topics

    @property
    def start_ns(self):
        return self._reader.start_time if self._reader.message_count else 0

    @property
    def end_ns(self):
        """Log time of the last message (inclusive), ns."""
        return self._reader.end_time - 1 if self._reader.message_count else 0

    @property
    def message_count(self):
        return self._reader.message_count

    def messages(self, topics=None, start_ns=None, stop_ns=None):
        """Yield BagMessage in log-time order, optionally only some topics and [start, stop)."""
        if topics is None:
            conns = [c for group in self._connections.values() for c in group]
        else:
            conns = [c for t in topics for c in self._connections.get(t, ())]
            if not conns:
                return
        try:
            for conn, t_ns, raw in self._reader.messages(connections=conns, start=start_ns,
                                                         stop=stop_ns):
                yield BagMessage(conn.topic, t_ns, bytes(raw))
        except Exception as exc:  # noqa: BLE001 - rosbags' reader errors on a damaged chunk
            raise BagReaderError(f'bag {self.path} is damaged: {exc}') from exc

    def close(self):
        self._reader.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
