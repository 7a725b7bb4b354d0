"""Offered QoS profiles as rosbag2 (Jazzy, metadata v9) stores them, and rosbag2's adaptation.

rosbag2 writes each topic's offered profiles twice: as a YAML sequence in metadata.yaml
(version 9) and as a YAML *string* in the MCAP channel metadata ``offered_qos_profiles``.
Version 9 spells enums as rmw strings (``keep_last``, ``reliable``, ...); versions 4-8 used
the rmw integers. Durations are ``{sec, nsec}`` maps; the Foxy-era "infinite" spellings are
normalised to RMW_DURATION_INFINITE (2**63 - 1 ns), as rosbag2_storage/qos.cpp does.
"""

from dataclasses import dataclass, replace

import yaml

INFINITE_NS = 2**63 - 1
_FOXY_INFINITE = {(0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF), divmod(INFINITE_NS, 10**9)}

HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
               4: 'best_available'}
DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
              4: 'best_available'}
LIVELINESS = {0: 'system_default', 1: 'automatic', 2: 'manual_by_node', 3: 'manual_by_topic',
              4: 'unknown', 5: 'best_available'}

# Subscriber/publisher depths used instead of rosbag2's 10: large enough that a recorder or a
# 10x replay never overwrites a sample before the other side took it (see README).
RECORD_DEPTH = 100
PLAY_DEPTH_VOLATILE = 100
PLAY_DEPTH_LATCHED = 10


@dataclass(frozen=True)
class QosProfile:
    """One QoS profile with the fields rosbag2 records (enums as rmw strings, times in ns)."""

    history: str = 'keep_last'
    depth: int = 10
    reliability: str = 'reliable'
    durability: str = 'volatile'
    deadline_ns: int = 0
    lifespan_ns: int = 0
    liveliness: str = 'system_default'
    liveliness_lease_duration_ns: int = 0
    avoid_ros_namespace_conventions: bool = False


def _enum(value, table, field):
    if isinstance(value, bool):
        raise ValueError(f'QoS {field}: boolean is not a policy')
    if isinstance(value, int):
        if value not in table:
            raise ValueError(f'QoS {field}: unknown rmw value {value}')
        return table[value]
    text = str(value).strip().lower()
    if text not in table.values():
        raise ValueError(f'QoS {field}: unknown policy {value!r}')
    return text


def _time_ns(node, field):
    if node is None:
        return 0
    if isinstance(node, int):
        return node
    try:
        sec, nsec = int(node['sec']), int(node['nsec'])
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f'QoS {field}: expected {{sec, nsec}}, got {node!r}') from exc
    if (sec, nsec) in _FOXY_INFINITE:
        return INFINITE_NS
    return min(sec * 10**9 + nsec, INFINITE_NS)


def _time_node(ns):
    sec, nsec = divmod(int(ns), 10**9)
    return {'sec': sec, 'nsec': nsec}


def from_dict(node):
    """Parse one profile map (v9 strings or v4-v8 integers) into a QosProfile."""
    if not isinstance(node, dict):
        raise ValueError(f'QoS profile must be a map, got {type(node).__name__}')
    return QosProfile(
        history=_enum(node.get('history', 'keep_last'), HISTORY, 'history'),
        depth=int(node.get('depth', 0)),
        reliability=_enum(node.get('reliability', 'reliable'), RELIABILITY, 'reliability'),
        durability=_enum(node.get('durability', 'volatile'), DURABILITY, 'durability'),
        deadline_ns=_time_ns(node.get('deadline'), 'deadline'),
        lifespan_ns=_time_ns(node.get('lifespan'), 'lifespan'),
        liveliness=_enum(node.get('liveliness', 'system_default'), LIVELINESS, 'liveliness'),
        liveliness_lease_duration_ns=_time_ns(node.get('liveliness_lease_duration'),
                                              'liveliness_lease_duration'),
        avoid_ros_namespace_conventions=bool(node.get('avoid_ros_namespace_conventions', False)),
    )


def to_dict(profile):
    """Return the metadata v9 map of a profile, keys in rosbag2's order."""
    return {
        'history': profile.history,
        'depth': int(profile.depth),
        'reliability': profile.reliability,
        'durability': profile.durability,
        'deadline': _time_node(profile.deadline_ns),
        'lifespan': _time_node(profile.lifespan_ns),
        'liveliness': profile.liveliness,
        'liveliness_lease_duration': _time_node(profile.liveliness_lease_duration_ns),
        'avoid_ros_namespace_conventions': bool(profile.avoid_ros_namespace_conventions),
    }


def load_profiles(value):
    """Parse offered_qos_profiles: a YAML string (MCAP channel, v4-v8) or a list (v9)."""
    if value is None or value == '' or value == []:
        return []
    if isinstance(value, (bytes, str)):
        try:
            value = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise ValueError(f'offered_qos_profiles is not YAML: {exc}') from exc
        if value is None:
            return []
    if not isinstance(value, list):
        raise ValueError('offered_qos_profiles must be a sequence of profiles')
    return [from_dict(node) for node in value]


def dump_profiles(profiles):
    """Return offered_qos_profiles as the YAML string rosbag2 puts in MCAP channel metadata."""
    return yaml.safe_dump([to_dict(p) for p in profiles], sort_keys=False,
                          default_flow_style=False).rstrip('\n')


def subscription_profile(offered, topic='', depth=RECORD_DEPTH):
    """Adapt a recorder's request to the publishers' offers (rosbag2 adapt_request_to_offers).

    Reliable only if every publisher is reliable, transient local only if every publisher is;
    otherwise the weaker policy connects to all. /tf_static is always requested transient
    local (tf2's static listener QoS) unless a publisher offers volatile, which could not match.
    depth is the minimum subscriber queue depth. Returns (profile, warning or '').
    """
    warning = ''
    if not offered:
        latched = topic == '/tf_static'
        return QosProfile(depth=depth,
                          durability='transient_local' if latched else 'volatile'), warning
    reliable = [p.reliability == 'reliable' for p in offered]
    latched = [p.durability == 'transient_local' for p in offered]
    if any(reliable) and not all(reliable):
        warning = (f'{topic}: some publishers are best effort, recording best effort; '
                   'messages of the reliable publishers may be dropped')
    if any(latched) and not all(latched):
        warning = (f'{topic}: some publishers are volatile, recording volatile; '
                   'latched messages published earlier are not retrieved')
    depth = max([depth] + [p.depth for p in offered])
    return QosProfile(history='keep_last', depth=depth,
                      reliability='reliable' if all(reliable) else 'best_effort',
                      durability='transient_local' if all(latched) else 'volatile'), warning


def _effectively_same(profiles):
    ref = profiles[0]
    return all((p.reliability, p.durability, p.deadline_ns, p.liveliness,
                p.liveliness_lease_duration_ns)
               == (ref.reliability, ref.durability, ref.deadline_ns, ref.liveliness,
                   ref.liveliness_lease_duration_ns) for p in profiles[1:])


def playback_profile(recorded, topic=''):
    """Choose a player's publisher QoS from the recorded offers (rosbag2 adapt_offer...).

    Identical offers (ignoring history and lifespan) are replayed as recorded, with a keep-last
    history deep enough for a fast replay; mixed offers fall back to reliable volatile.
    Returns (profile, warning or '').
    """
    if not recorded:
        return QosProfile(depth=PLAY_DEPTH_VOLATILE), ''
    if not _effectively_same(recorded):
        return QosProfile(depth=PLAY_DEPTH_VOLATILE), (
            f'{topic}: the recorded publishers offered different QoS; replaying with the '
            'default (reliable, volatile)')
    first = recorded[0]
    reliability = first.reliability if first.reliability in ('reliable', 'best_effort') \
        else 'reliable'
    durability = first.durability if first.durability in ('transient_local', 'volatile') \
        else 'volatile'
    base = PLAY_DEPTH_LATCHED if durability == 'transient_local' else PLAY_DEPTH_VOLATILE
    depth = max(base, first.depth if first.history == 'keep_last' else 0)
    liveliness = first.liveliness if first.liveliness in ('automatic', 'manual_by_topic') \
        else 'system_default'
    return replace(first, history='keep_last', depth=depth, reliability=reliability,
                   durability=durability, liveliness=liveliness, lifespan_ns=0), ''
