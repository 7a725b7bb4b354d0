"""The SICK LD-OEM 1000 Ethernet USP protocol: plain Python and numpy, no rclpy."""
