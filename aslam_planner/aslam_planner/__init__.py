"""A* path planning on the inflated occupancy grid and the active-SLAM exploration loop."""
