"""LoRa link core: codec, MAC, airtime, duty-cycle budget, kinematics, odometry (no rclpy)."""
