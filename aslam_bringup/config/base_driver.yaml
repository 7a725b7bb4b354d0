# aslam_base_lora `base_driver`: only what differs from the node's defaults (its README lists
# them all). On the robot set port and key_file (robot.launch.py passes them); the demo sets
# both per run.
base_driver:
  ros__parameters:
    max_speed_mps: 0.3            # path following speed on the base (default 0.4)
