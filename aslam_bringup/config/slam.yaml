# aslam_slam `slam`: only what differs from the node's defaults (its README lists them all).
# The demo sets initial_pose to the start pose, so the map is in the world frame.
slam:
  ros__parameters:
    map_update_rest_distance: 0.1 # also the scan where the robot stops (the view from a goal)
    range_min_m: 0.15
    refine_warmup_m: 3.0          # 360° LD-OEM: polish the first 3 m (start-up yaw bias)
