# aslam_explorer `explorer`: only what differs from the node's defaults (its README lists them
# all); today nothing does. Robot geometry comes from robot.yaml. An Explore goal sets aoi,
# max_iterations and strategy for its run.
explorer:
  ros__parameters: {}
