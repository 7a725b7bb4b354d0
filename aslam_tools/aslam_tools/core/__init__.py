"""Bag, schema and QoS cores of aslam_tools: plain Python, no rclpy, no message types."""
