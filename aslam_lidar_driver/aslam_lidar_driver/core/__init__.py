"""The driver core: session, driver loop, clock mapping, scan conversion (no rclpy)."""
