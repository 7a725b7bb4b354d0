# aslam_lidar_driver `ld_oem_driver`: SICK LD-OEM 1000 over TCP -> /scan.
# On the robot: host/port of the device (factory default 192.168.1.10:49152).
# The demo points it at the emulator (host 127.0.0.1, a free port).
ld_oem_driver:
  ros__parameters:
    host: 192.168.1.10
    port: 49152
    frame_id: laser
    motor_hz: 5                   # 5 Hz is plenty at 0.25 m/s and keeps 2 cores free
    angle_step_deg: 0.5           # 720 beams
    range_min_m: 0.15
    range_max_m: 30.0
    echo: false
    publish_tf: true
    mount_x: 0.0
    mount_y: 0.0
    mount_yaw: 0.0
