# aslam_planner `planner`: only what differs from the node's defaults (its README lists them
# all); today nothing does. Robot geometry comes from robot.yaml.
planner:
  ros__parameters: {}
