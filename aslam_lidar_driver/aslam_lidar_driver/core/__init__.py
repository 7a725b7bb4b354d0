"""LD-OEM 1000 protocol and driver core: plain Python and numpy, no rclpy."""
