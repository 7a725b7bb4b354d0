"""The aslam LoRa base link protocol (docs/lora_protocol.md), plain Python, no rclpy."""
