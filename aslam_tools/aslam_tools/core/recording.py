"""Recording core: which topics to record, and a writer thread that never blocks DDS callbacks.

The node's subscription callbacks only enqueue (topic, receive time, bytes); one thread owns
the BagWriter and drains the queue. Stopping drains everything queued before closing, so a
recording finalised on SIGINT holds every message that reached the process. When no message
comes the thread still wakes every TICK_S to let the writer flush on time (crash safety).
"""

from dataclasses import dataclass, field
import queue
import re
import threading

from .bag_writer import BagWriter

_STOP = object()
TICK_S = 0.05


def is_hidden(topic):
    """Return True for hidden topics (a name component starting with '_', e.g. action ones)."""
    return any(part.startswith('_') for part in topic.split('/') if part)


@dataclass
class TopicSelector:
    """Decide whether to record a topic: explicit names, --all, regex include and exclude."""

    topics: tuple = ()
    all_topics: bool = False
    include_hidden: bool = False
    regex: str = ''
    exclude: str = ''
    _regex: object = field(init=False, default=None, repr=False)
    _exclude: object = field(init=False, default=None, repr=False)

    def __post_init__(self):
        try:
            self._regex = re.compile(self.regex) if self.regex else None
            self._exclude = re.compile(self.exclude) if self.exclude else None
        except re.error as exc:
            raise ValueError(f'bad topic regular expression: {exc}') from exc
        if not (self.topics or self.all_topics or self.regex):
            raise ValueError('name topics to record, or pass --all or --regex')

    def wanted(self, topic):
        if topic in self.topics:
            return True
        if self._exclude is not None and self._exclude.fullmatch(topic):
            return False
        if is_hidden(topic) and not self.include_hidden:
            return False
        if self.all_topics:
            return True
        return bool(self._regex is not None and self._regex.fullmatch(topic))


@dataclass
class RecordStats:
    """Counters of a recording (written per topic, write errors)."""

    written: dict = field(default_factory=dict)
    errors: int = 0
    last_error: str = ''


class ThreadedBagRecorder:
    """Own a BagWriter on a background thread; add_topic/record are thread-safe and never block.

    on_error(text) is called from the writer thread when a write fails (counted, not raised).
    """

    def __init__(self, writer: BagWriter, on_error=None):
        self.writer = writer
        self.stats = RecordStats()
        self._queue = queue.SimpleQueue()
        self._on_error = on_error
        self._thread = threading.Thread(target=self._run, name='bag-writer', daemon=True)
        self._thread.start()
        self._stopped = False

    def add_topic(self, name, type_name, definition, offered_qos):
        self._queue.put(('topic', name, type_name, definition, tuple(offered_qos)))

    def record(self, topic, log_time_ns, data, publish_time_ns=None):
        self._queue.put(('msg', topic, log_time_ns, data, publish_time_ns))

    def pending(self):
        return self._queue.qsize()

    def stop(self, timeout_s=60.0):
        """Write everything queued so far, close the bag; return True if the thread finished."""
        if self._stopped:
            return not self._thread.is_alive()
        self._stopped = True
        self._queue.put(_STOP)
        self._thread.join(timeout_s)
        return not self._thread.is_alive()

    def _run(self):
        try:
            while True:
                try:
                    item = self._queue.get(timeout=TICK_S)
                except queue.Empty:
                    self._tick()
                    continue
                if item is _STOP:
                    break
                try:
                    if item[0] == 'topic':
                        self.writer.add_topic(*item[1:])
                    else:
                        _, topic, t_ns, data, pub_ns = item
                        self.writer.write(topic, t_ns, data, pub_ns)
                        self.stats.written[topic] = self.stats.written.get(topic, 0) + 1
                except Exception as exc:  # disk errors must not kill the recorder
                    self._failed(exc)
        finally:
            self.writer.close()

    def _tick(self):
        try:
            self.writer.tick()
        except Exception as exc:  # a full disk must not kill the recorder either
            self._failed(exc)

    def _failed(self, exc):
        self.stats.errors += 1
        self.stats.last_error = str(exc)
        if self._on_error is not None:
            self._on_error(str(exc))
