"""SICK LD-OEM 1000 TCP driver publishing sensor_msgs/LaserScan."""
