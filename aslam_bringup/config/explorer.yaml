# aslam_explorer `explorer`: the exploration loop (Explore action /explore).
# An Explore goal overrides aoi, max_iterations and strategy for its run.
explorer:
  ros__parameters:
    max_iterations: 50            # the paper's k
    strategy: paper
    aoi: [0.0, 0.0, 0.0, 0.0]     # [x_min, x_max, y_min, y_max]; empty = frontier default
    arrival_tolerance_m: 0.3
    goal_tolerance_m: 0.25
    nominal_speed_mps: 0.25
    progress_timeout_s: 30.0
    scan_silence_s: 3.0
    odom_silence_s: 10.0          # base telemetry over LoRa arrives at ~1 Hz, later under load
    pose_silence_s: 5.0           # SLAM pose (slam/pose per scan); /map is only sent on change
    silence_limit_s: 60.0
    return_home: true
    autostart: false
    replan_on_blocked: true       # while moving: re-plan when the new /map blocks the path ahead
    max_replans_per_goal: 5       # cap per goal (each new path costs LoRa airtime)
    replan_check_period_s: 1.0    # check the path against /map at most this often
    replan_deviation_m: 0.12      # re-plan when SLAM sees the robot this far off the path
    robot_radius_m: 0.25          # keep equal to the planner's (lethal = radius + margin)
    inflation_margin_m: 0.04
