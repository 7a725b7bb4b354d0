"""QoS profiles <-> rosbag2 metadata (v9 strings, v8 integers) and rosbag2's QoS adaptation."""

from hypothesis import given, settings
from hypothesis import strategies as st
import pytest
import yaml

from aslam_tools.core import qos_yaml
from aslam_tools.core.qos_yaml import INFINITE_NS, QosProfile

# What rosbag2 (Jazzy) wrote for a publisher seen in the graph, version 8 spelling (from a
# rosbag2_tests resource bag): integers, history unknown with depth 0, Fast DDS "infinite".
JAZZY_V8 = ('- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n'
            '    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n'
            '    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n'
            '    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false')

times = st.one_of(st.just(0), st.just(INFINITE_NS), st.integers(0, 10**12))
profiles = st.builds(
    QosProfile,
    history=st.sampled_from(sorted(qos_yaml.HISTORY.values())),
    depth=st.integers(0, 10000),
    reliability=st.sampled_from(sorted(qos_yaml.RELIABILITY.values())),
    durability=st.sampled_from(sorted(qos_yaml.DURABILITY.values())),
    deadline_ns=times, lifespan_ns=times,
    liveliness=st.sampled_from(sorted(qos_yaml.LIVELINESS.values())),
    liveliness_lease_duration_ns=times,
    avoid_ros_namespace_conventions=st.booleans())


@settings(max_examples=60, deadline=None)
@given(st.lists(profiles, max_size=4))
def test_profiles_round_trip_through_channel_string_and_v9_list(items):
    assert qos_yaml.load_profiles(qos_yaml.dump_profiles(items)) == items
    assert qos_yaml.load_profiles([qos_yaml.to_dict(p) for p in items]) == items


def test_v9_string_enums_and_sec_nsec_layout():
    node = yaml.safe_load(qos_yaml.dump_profiles([QosProfile(durability='transient_local',
                                                              depth=1)]))[0]
    assert list(node) == ['history', 'depth', 'reliability', 'durability', 'deadline',
                          'lifespan', 'liveliness', 'liveliness_lease_duration',
                          'avoid_ros_namespace_conventions']
    assert node['history'] == 'keep_last' and node['durability'] == 'transient_local'
    assert node['deadline'] == {'sec': 0, 'nsec': 0}


def test_v8_integer_profiles_from_a_jazzy_bag():
    (p,) = qos_yaml.load_profiles(JAZZY_V8)
    assert (p.history, p.depth, p.reliability, p.durability) == (
        'unknown', 0, 'reliable', 'volatile')
    assert p.deadline_ns == p.lifespan_ns == p.liveliness_lease_duration_ns == INFINITE_NS
    assert p.liveliness == 'automatic'


@pytest.mark.parametrize('sec, nsec', [(0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF)])
def test_foxy_infinities_become_rmw_infinite(sec, nsec):
    node = qos_yaml.to_dict(QosProfile())
    node['deadline'] = {'sec': sec, 'nsec': nsec}
    assert qos_yaml.from_dict(node).deadline_ns == INFINITE_NS


@pytest.mark.parametrize('bad', ['history: 9', '- history: keep_some', '- {depth: 1, '
                                 'deadline: 5s}', 'not: [a list'])
def test_bad_profiles_raise_value_error(bad):
    with pytest.raises(ValueError):
        qos_yaml.load_profiles(bad)


def test_empty_profiles():
    assert qos_yaml.load_profiles('') == [] and qos_yaml.load_profiles(None) == []


def test_request_is_reliable_and_latched_only_if_every_publisher_is():
    latched = QosProfile(durability='transient_local', depth=1)
    sensor = QosProfile(reliability='best_effort', depth=5)
    profile, warning = qos_yaml.subscription_profile([latched], '/map')
    assert (profile.reliability, profile.durability) == ('reliable', 'transient_local')
    assert profile.depth >= qos_yaml.RECORD_DEPTH and not warning
    profile, warning = qos_yaml.subscription_profile([latched, sensor], '/mixed')
    assert (profile.reliability, profile.durability) == ('best_effort', 'volatile')
    assert '/mixed' in warning
    profile, _ = qos_yaml.subscription_profile([], '/tf_static')
    assert profile.durability == 'transient_local'
    profile, _ = qos_yaml.subscription_profile([QosProfile(depth=500)], '/deep', depth=10)
    assert profile.depth == 500


def test_playback_keeps_recorded_policies_with_a_deep_history():
    recorded = qos_yaml.load_profiles(JAZZY_V8)
    profile, warning = qos_yaml.playback_profile(recorded, '/t')
    assert not warning
    assert (profile.history, profile.reliability, profile.durability) == (
        'keep_last', 'reliable', 'volatile')
    assert profile.depth == qos_yaml.PLAY_DEPTH_VOLATILE and profile.lifespan_ns == 0
    latched, _ = qos_yaml.playback_profile([QosProfile(durability='transient_local', depth=1)])
    assert latched.durability == 'transient_local' and latched.depth == qos_yaml.PLAY_DEPTH_LATCHED


def test_playback_falls_back_to_default_for_mixed_offers():
    mixed = [QosProfile(), QosProfile(reliability='best_effort')]
    profile, warning = qos_yaml.playback_profile(mixed, '/mixed')
    assert warning and profile.reliability == 'reliable' and profile.durability == 'volatile'
    # history and lifespan do not count as a difference (rosbag2 all_profiles_effectively_same)
    same, warning = qos_yaml.playback_profile([QosProfile(depth=1), QosProfile(depth=7,
                                                                               lifespan_ns=5)])
    assert not warning and same.reliability == 'reliable'
