"""The QoS profiles of the project's topics (ARCHITECTURE.md §3), defined once."""

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

# /tf as tf2_ros's TransformBroadcaster: reliable, volatile, depth 100.
TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
# /tf_static as tf2_ros's StaticTransformBroadcaster: latched for late joiners.
TF_STATIC_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL,
                           history=HistoryPolicy.KEEP_LAST)
# /map, /plan and other latched state: the newest message reaches late joiners.
MAP_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
LATCHED_QOS = MAP_QOS
# /scan: sensor data (best effort, depth 5).
SENSOR_QOS = qos_profile_sensor_data

__all__ = ['LATCHED_QOS', 'MAP_QOS', 'SENSOR_QOS', 'TF_QOS', 'TF_STATIC_QOS']
