"""Readers of recorded LiDAR logs (CARMEN, BreezySLAM, rosbag2/MCAP) with one interface."""
