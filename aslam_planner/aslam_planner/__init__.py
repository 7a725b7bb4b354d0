"""A* path planning on the inflated occupancy grid: costmaps, inflation, smoothing."""
