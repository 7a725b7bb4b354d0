"""KISS-ICP scan registration fused with wheel odometry, occupancy grid mapping and map I/O."""
