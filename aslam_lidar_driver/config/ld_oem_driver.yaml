# ld_oem_driver on the real robot: SICK LD-OEM 1000 on its factory address, 10 Hz, 0.5 deg.
# ros2 run aslam_lidar_driver ld_oem_driver --ros-args --params-file <this file>
# Every parameter is listed with its default; see the package section of the README.
/**/ld_oem_driver:
  ros__parameters:
    host: 192.168.1.10          # device IP (factory default); the device is the TCP server
    port: 49152                 # device TCP port
    frame_id: laser             # frame of /scan
    base_frame_id: base_link    # parent of the mounting transform on /tf_static
    sensor_id: 1                # written with the global configuration (1-254)
    motor_hz: 10                # 5-20 Hz; pulse limits: 14.4 kHz peak, 10.8 kHz mean
    angle_step_deg: 0.5         # 0.125, 0.25, 0.375, 0.5, 0.625, 0.75 or 1.0
    sectors_deg: []             # [min, max, ...] laser-frame degrees CCW; [] = full circle
    inverted: false             # true if the scanner hangs upside down
    range_min_m: 0.5
    range_max_m: 250.0
    echo: false                 # true: request echo amplitudes, published as intensities
    connect_timeout_s: 2.0
    reply_timeout_s: 2.0        # per command reply, also the motor spin-up limit
    stream_timeout_s: 1.0       # no profile for this long = link lost, reconnect
    reconnect_backoff_s: 0.1    # first retry delay, doubled per failure ...
    reconnect_backoff_max_s: 1.0  # ... up to this
    publish_tf: true            # base_frame_id -> frame_id on /tf_static
    mount_x: 0.0                # laser position on the base (m) and yaw (rad):
    mount_y: 0.0                # measure these on the robot
    mount_yaw: 0.0
    diagnostics_period_s: 1.0
