"""Shared plain-Python building blocks of aslam (no rclpy outside aslam_common.ros)."""
