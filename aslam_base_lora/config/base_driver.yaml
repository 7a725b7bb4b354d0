# aslam_base_lora `base_driver`: the mecanum base over an authenticated LoRa link.
# Simulation defaults (the demo sets port and key_file per run; the sim's base emulator
# uses the same radio settings). On a real robot set port to the module's device
# (e.g. /dev/ttyUSB0), key_file to the key shared with the base firmware, and the radio
# settings to what both modules are configured for.
base_driver:
  ros__parameters:
    use_sim_time: true
    port: /tmp/aslam_base           # pty symlink made by the sim (sim base_port)
    baud: 9600
    key_file: ''                    # required: >= 16 raw bytes, same file as the sim's
    sf: 7
    bw_khz: 125.0
    cr: 1                           # 4/5
    preamble: 8
    region: EU868
    sub_band: g3                    # 869.4-869.65 MHz, 10 % duty cycle
    max_packet: 240                 # E22-class module; 58 for E32
    wheel_radius: 0.05              # keep equal to the sim's wheel_radius_m
    l: 0.2                          # sim wheel_lx_m
    b: 0.2                          # sim wheel_ly_m
    max_speed_mps: 0.4
    max_vx_mps: 0.5
    max_vy_mps: 0.5
    max_wz_radps: 1.0
    goal_tolerance_m: 0.05
    telemetry_period: 1.0           # ODOM ~1 Hz: /odom arrives at this rate
    command_timeout: 1.0            # deadman on the base
    keepalive_period: 0.45
    link_timeout: 3.0
    path_simplify_tolerance_m: 0.02
    path_refresh_m: 0.0             # > 0: map->odom moved the rest of a map-frame path this far:
                                    # resend it (trusts SLAM over odometry; see the README)
    path_refresh_period_s: 2.0      # ... at most this often (air time)
    path_refresh_horizon_m: 2.0     # drift measured over this much path ahead of the robot
    path_refresh_smoothing_s: 3.0   # ... with the mean map->odom of this many seconds
    follow_plan_topic: false        # the explorer drives through the follow_path action
    assume_identity_map_odom: true
    map_frame: map
    odom_frame: odom
    base_frame: base_link
    publish_tf: true
