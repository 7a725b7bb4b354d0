"""rclpy-facing conversions: QoS profiles, message classes from type names, graph QoS."""

import importlib

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from .core import qos_yaml

_HISTORY = {'system_default': HistoryPolicy.SYSTEM_DEFAULT, 'keep_last': HistoryPolicy.KEEP_LAST,
            'keep_all': HistoryPolicy.KEEP_ALL, 'unknown': HistoryPolicy.UNKNOWN}
_RELIABILITY = {'system_default': ReliabilityPolicy.SYSTEM_DEFAULT,
                'reliable': ReliabilityPolicy.RELIABLE,
                'best_effort': ReliabilityPolicy.BEST_EFFORT,
                'unknown': ReliabilityPolicy.UNKNOWN,
                'best_available': ReliabilityPolicy.BEST_AVAILABLE}
_DURABILITY = {'system_default': DurabilityPolicy.SYSTEM_DEFAULT,
               'transient_local': DurabilityPolicy.TRANSIENT_LOCAL,
               'volatile': DurabilityPolicy.VOLATILE, 'unknown': DurabilityPolicy.UNKNOWN,
               'best_available': DurabilityPolicy.BEST_AVAILABLE}
_LIVELINESS = {'system_default': LivelinessPolicy.SYSTEM_DEFAULT,
               'automatic': LivelinessPolicy.AUTOMATIC,
               'manual_by_topic': LivelinessPolicy.MANUAL_BY_TOPIC,
               'unknown': LivelinessPolicy.UNKNOWN,
               'best_available': LivelinessPolicy.BEST_AVAILABLE}


def _name(table, value):
    return next(k for k, v in table.items() if v == value)


def _ns(duration):
    return int(getattr(duration, 'nanoseconds', duration) or 0)


def to_rclpy_qos(profile):
    """Return the rclpy QoSProfile of a core QosProfile (usable for publish or subscribe)."""
    qos = QoSProfile(depth=max(1, int(profile.depth)))
    qos.history = _HISTORY.get(profile.history, HistoryPolicy.KEEP_LAST)
    if qos.history not in (HistoryPolicy.KEEP_LAST, HistoryPolicy.KEEP_ALL):
        qos.history = HistoryPolicy.KEEP_LAST
    qos.reliability = _RELIABILITY[profile.reliability]
    qos.durability = _DURABILITY[profile.durability]
    qos.liveliness = _LIVELINESS.get(profile.liveliness, LivelinessPolicy.SYSTEM_DEFAULT)
    qos.deadline = Duration(nanoseconds=profile.deadline_ns)
    qos.lifespan = Duration(nanoseconds=profile.lifespan_ns)
    qos.liveliness_lease_duration = Duration(nanoseconds=profile.liveliness_lease_duration_ns)
    qos.avoid_ros_namespace_conventions = bool(profile.avoid_ros_namespace_conventions)
    return qos


def from_rclpy_qos(qos):
    """Return the core QosProfile of an rclpy QoSProfile (e.g. a graph endpoint's offer)."""
    return qos_yaml.QosProfile(
        history=_name(_HISTORY, qos.history), depth=int(qos.depth),
        reliability=_name(_RELIABILITY, qos.reliability),
        durability=_name(_DURABILITY, qos.durability),
        deadline_ns=_ns(qos.deadline), lifespan_ns=_ns(qos.lifespan),
        liveliness=_name(_LIVELINESS, qos.liveliness),
        liveliness_lease_duration_ns=_ns(qos.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(qos.avoid_ros_namespace_conventions))


def offered_qos(node, topic):
    """Return the QoS profiles the publishers of topic offer now (from the ROS graph)."""
    return [from_rclpy_qos(info.qos_profile)
            for info in node.get_publishers_info_by_topic(topic)]


def message_class(type_name):
    """Import the Python class of 'pkg/msg/Name' (or 'pkg/Name'); raise ImportError if absent."""
    parts = type_name.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ImportError(f'not a message type name: {type_name!r}')
    package, namespace, name = parts
    module = importlib.import_module(f'{package}.{namespace}')
    try:
        return getattr(module, name)
    except AttributeError as exc:
        raise ImportError(f'{package}.{namespace} has no type {name}') from exc
