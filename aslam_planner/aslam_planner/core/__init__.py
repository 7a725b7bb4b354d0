"""A* planning core: no rclpy, numpy arrays in and out."""
