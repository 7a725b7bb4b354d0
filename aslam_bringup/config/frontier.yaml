# aslam_frontier `frontier`: Algorithm 1 goal selection (paper default) + failure removers.
frontier:
  ros__parameters:
    strategy: paper               # paper | nearest | explore_lite | info_gain
    k: 7                          # the paper's K
    seed: 0
    robot_radius_m: 0.25          # keep equal to the planner's
    inflation_margin_m: 0.04      # keep equal to the planner's (same lethal radius, 0.29 m)
    snap_goals: true
    goals_avoid_unknown: true     # goals keep the lethal radius from unknown next to obstacles
    hysteresis: true
    blacklist_radius_m: 1.0
    blacklist_expiry_s: 600.0     # sim s; shorter than a trip across the map: goals ping-pong
    check_reachability: true
