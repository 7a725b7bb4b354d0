"""base_driver helpers with no rclpy: path thinning and map->odom path refresh."""
