"""Goal selection core (paper's Algorithm 1 + failure-removers + baselines): no rclpy."""
