# The robot's geometry, for every node: the demo and the launch files pass this file first,
# then the node's own YAML. A node that has no such parameter ignores it.
# Cells closer than robot_radius_m + inflation_margin_m (0.29 m) to an obstacle are lethal to
# the robot centre: 0.6 m doors pass; the planner's wall cost, not a margin, keeps paths off walls.
/**:
  ros__parameters:
    robot_radius_m: 0.25          # disc footprint (frontier, planner, explorer, sim)
    inflation_margin_m: 0.04      # safety margin on top of the radius (frontier, planner, explorer)
