"""Recording core (topic selection, writer thread) and playback timing / remaps."""

from hypothesis import given, settings
from hypothesis import strategies as st
import pytest

from aslam_tools.core.bag_reader import BagReader
from aslam_tools.core.bag_writer import BagWriter
from aslam_tools.core.playback import PlaybackClock, PlaybackStats, parse_remaps
from aslam_tools.core.recording import ThreadedBagRecorder, TopicSelector, is_hidden
from aslam_tools.core.schemas import message_definition


def test_hidden_topics():
    assert is_hidden('/explore/_action/feedback') and is_hidden('/_x')
    assert not is_hidden('/scan') and not is_hidden('/a_b/c_')


def test_topic_selection():
    sel = TopicSelector(topics=('/scan', '/explore/_action/status'))
    assert sel.wanted('/scan') and sel.wanted('/explore/_action/status')
    assert not sel.wanted('/map')
    every = TopicSelector(all_topics=True, exclude='/rosout|/parameter_events')
    assert every.wanted('/map') and not every.wanted('/rosout')
    assert not every.wanted('/explore/_action/feedback')
    assert TopicSelector(all_topics=True, include_hidden=True).wanted('/a/_action/feedback')
    assert TopicSelector(regex='/slam/.*').wanted('/slam/pose')
    assert not TopicSelector(regex='/slam/.*').wanted('/scan')
    with pytest.raises(ValueError):
        TopicSelector()
    with pytest.raises(ValueError):
        TopicSelector(regex='([')


def test_threaded_recorder_writes_everything_queued_before_stop(tmp_path):
    rec = ThreadedBagRecorder(BagWriter(tmp_path / 'bag'))
    rec.add_topic('/s', 'std_msgs/msg/String', message_definition('std_msgs/msg/String'), ())
    payloads = [b'\0\1\0\0' + i.to_bytes(4, 'little') for i in range(2000)]
    for i, data in enumerate(payloads):
        rec.record('/s', 1000 + i, data)
    assert rec.stop(timeout_s=30)
    assert rec.stats.written == {'/s': 2000} and rec.stats.errors == 0
    with BagReader(tmp_path / 'bag') as r:
        assert [m.data for m in r.messages()] == payloads


def test_threaded_recorder_counts_write_errors(tmp_path):
    errors = []
    rec = ThreadedBagRecorder(BagWriter(tmp_path / 'bag'), on_error=errors.append)
    rec.record('/never_added', 1, b'x')
    assert rec.stop()
    assert rec.stats.errors == 1 and 'never_added' in errors[0]


@settings(max_examples=50, deadline=None)
@given(st.floats(0.05, 50.0), st.integers(0, 10**18), st.floats(0, 1e6),
       st.integers(0, 10**12))
def test_clock_maps_bag_time_to_wall_time_and_back(rate, start_ns, wall0, offset_ns):
    clock = PlaybackClock(rate, start_ns, wall0)
    wall = clock.wall_time_of(start_ns + offset_ns)
    assert wall == pytest.approx(wall0 + offset_ns * 1e-9 / rate, rel=1e-12, abs=1e-9)
    assert abs(clock.bag_time_at(wall) - (start_ns + offset_ns)) <= max(
        2_000, 1e-15 * (start_ns + offset_ns) * rate)


def test_rate_must_be_positive():
    with pytest.raises(ValueError):
        PlaybackClock(0.0, 0, 0.0)


def test_remaps():
    assert parse_remaps(['/scan:=/scan2', 'map:=other/map']) == {'/scan': '/scan2',
                                                                 '/map': '/other/map'}
    for bad in (['scan'], [':=/x'], ['/x:=']):
        with pytest.raises(ValueError):
            parse_remaps(bad)


def test_stats():
    stats = PlaybackStats()
    stats.count('/a', 0.001)
    stats.count('/a', 0.02)
    stats.count('/b', 0.0)
    assert stats.total == 3 and stats.published == {'/a': 2, '/b': 1}
    assert stats.late_over_10ms == 1 and stats.max_late_s == 0.02
