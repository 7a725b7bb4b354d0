# aslam_sim `sim`: only what differs from the node's defaults (its README lists them all).
# The demo sets world, seed, speed, start_pose, lidar_port, base_port and key_file per run.
sim:
  ros__parameters:
    use_sim_time: true
