"""Exploration loop core: no rclpy, timestamps and answers in, command objects out."""
