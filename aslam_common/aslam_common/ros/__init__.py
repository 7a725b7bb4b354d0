"""The ROS-facing half of aslam_common: QoS profiles, the node runner, the parameter helper."""
