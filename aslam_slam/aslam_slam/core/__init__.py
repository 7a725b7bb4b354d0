"""SLAM core: registration, occupancy grid, pose graph; no rclpy, no message types."""
