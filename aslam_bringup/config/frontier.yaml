# aslam_frontier `frontier`: only what differs from the node's defaults (its README lists them
# all); today nothing does. Robot geometry comes from robot.yaml.
frontier:
  ros__parameters: {}
