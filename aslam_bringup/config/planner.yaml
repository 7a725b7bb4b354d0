# aslam_planner `planner`: A* on the inflated grid (/planner/plan_path, /plan).
planner:
  ros__parameters:
    robot_radius_m: 0.25          # keep equal to the frontier node's
    inflation_margin_m: 0.04      # lethal radius 0.29 m (0.6 m gaps pass); as nav2: the wall
                                  # cost below, not a hard margin, keeps paths off walls
    unknown_policy: lethal        # free | lethal | costly
    wall_cost_weight: 5.0
    wall_cost_distance_m: 0.5
    smoothing: true
    centre_goals: true            # goals step (within tolerance) to the most room
