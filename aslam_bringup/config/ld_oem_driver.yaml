# aslam_lidar_driver `ld_oem_driver`: only what differs from the node's defaults (its README
# lists them all). On the robot set host/port (robot.launch.py passes them) and the mount pose.
ld_oem_driver:
  ros__parameters:
    motor_hz: 5                   # 5 Hz is plenty at 0.25 m/s and keeps 2 cores free
    range_min_m: 0.15
    range_max_m: 30.0
