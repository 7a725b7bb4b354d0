# aslam_slam `slam`: KISS-ICP + wheel odometry -> /map, map->odom, /slam/pose.
# The demo sets initial_pose to the start pose, so the map is in the world frame.
slam:
  ros__parameters:
    initial_pose: [0.0, 0.0, 0.0]
    resolution: 0.05
    map_update_distance: 0.5      # the paper's: a scan into the grid every 0.5 m
    map_update_angle: 0.5
    map_update_rest_distance: 0.1 # and the scan where the robot stops (the view from a goal)
    map_update_rest_angle: 0.2
    range_min_m: 0.15
    range_max_m: 30.0
    use_odometry: true
    refine_warmup_m: 3.0           # 360° LD-OEM: polish the first 3 m (start-up yaw bias)
    loop_closure: true
    map_publish_period_s: 1.0
    occupied_thresh: 0.25          # = free_thresh: mixed evidence is occupied, never unknown
    free_thresh: 0.25
