# Default parameters of the aslam_slam `slam` node (ros2 run aslam_slam slam --ros-args
# --params-file slam.yaml). The offline tool reads the same file: offline_slam --params.
slam:
  ros__parameters:
    # fixed frame of the map and of /slam/pose
    map_frame: map
    # odometry frame (parent of base_frame on /tf)
    odom_frame: odom
    # robot body frame
    base_frame: base_link
    # map-frame pose [x, y, yaw] of base_frame at the first scan
    initial_pose: [0.0, 0.0, 0.0]
    # occupancy grid cell size in m
    resolution: 0.05
    # integrate a scan into the grid after this travel in m (paper: 0.5)
    map_update_distance: 0.5
    # ... or after this rotation in rad
    map_update_angle: 0.5
    # also integrate the scan where the robot comes to rest (still for 2 scans) at least this
    # far in m from the last integrated one: the view from each goal (0 = off)
    map_update_rest_distance: 0.0
    # ... or turned at least this far in rad
    map_update_rest_angle: 0.2
    # ignore returns closer than this (chassis hits)
    range_min_m: 0.1
    # ignore returns farther than this (treated as no return)
    range_max_m: 30.0
    # no-return beams mark free space up to this range (0 = never)
    no_return_clear_m: 4.0
    # a beam that hits clears cells only up to this far short of the hit (pose noise along the
    # beam must not erode walls); that last stretch is observed with its evidence unchanged
    # (published free while nothing else is known of it)
    hit_free_margin_m: 0.05
    # a hit marks the cell this far behind the measured point (below the resolution): a
    # surface on a cell border then marks that one cell, not also the free one in front
    hit_depth_m: 0.02
    # a cell is hit in a scan only if more of its beams end in it than go on through it
    # (within hit_free_margin_m of their ends): a few short returns do not thicken a wall
    hit_vote: true
    # use /odom as the registration motion prior
    use_odometry: true
    # odometry older than this (vs the scan) is not used
    odom_timeout_s: 2.0
    # longest constant-velocity extrapolation past the latest /odom
    odom_max_extrapolation_s: 1.5
    # correlative pre-alignment: auto (only without odometry), always, never
    coarse_search: auto
    # KISS-ICP voxel size
    kiss_voxel_size_m: 0.15
    # KISS-ICP local map radius
    kiss_max_range_m: 30.0
    # KISS-ICP points kept per voxel
    kiss_max_points_per_voxel: 20
    # KISS-ICP ICP iteration limit
    kiss_max_iterations: 100
    # KISS-ICP adaptive threshold start value
    kiss_initial_threshold_m: 1.0
    # KISS-ICP motion below which the threshold holds
    kiss_min_motion_m: 0.05
    # > 0: fixed correspondence threshold
    kiss_fixed_threshold_m: 0.0
    # KISS-ICP threads (0 = all cores)
    kiss_threads: 1
    # polish every scan of the first metres of travel with point-to-line ICP (removes a
    # start-up yaw bias with 360° scans; 0 = off)
    refine_warmup_m: 0.0
    # constraint ratio at or below which the weak direction follows odometry
    degenerate_ratio_low: 0.02
    # ratio at or above which ICP is trusted fully
    degenerate_ratio_high: 0.08
    # detect loops and optimise the pose graph
    loop_closure: true
    # look for loop candidates this close
    loop_search_radius_m: 4.0
    # candidates were passed at least this path ago
    loop_min_travel_m: 10.0
    # share of scan points a closure must fit
    loop_min_inlier_fraction: 0.65
    # published /map: p above free_thresh and at or above this → 100 (equal: no observed -1)
    occupied_thresh: 0.25
    # published /map: p at or below → 0
    free_thresh: 0.25
    # publish 0/100/-1 only (else graded 0..100)
    map_trinary: true
    # hard bound of the grid side (memory bound)
    max_map_side_m: 400.0
    # period of /map in s (published when changed)
    map_publish_period_s: 1.0
    # period of map→odom on /tf in s
    transform_publish_period_s: 0.05
    # map→odom is post-dated by this much (as slam_toolbox does) so lookups at now succeed
    transform_timeout_s: 0.1
    # wait this long (wall time) for base_frame→laser on /tf_static, then assume identity
    tf_wait_s: 2.0
