# aslam_sim `sim`: simulated world, robot body and device emulators.
# The demo sets world, seed, speed, start_pose, lidar_port, base_port and key_file per run.
sim:
  ros__parameters:
    use_sim_time: true
    clock_period_s: 0.02          # wall period of /clock
    ground_truth_rate_hz: 20.0    # /sim/ground_truth (sim time)
    robot_radius_m: 0.25
    max_vx_mps: 0.5
    max_vy_mps: 0.5
    max_wz_radps: 1.5
    wheel_radius_m: 0.05
    wheel_lx_m: 0.2
    wheel_ly_m: 0.2
    slip_noise_std: 0.02          # wheel slip makes odometry drift; SLAM corrects it
    slip_bias_std: 0.01
    scan_range_max_m: 30.0
    scan_noise_std_m: 0.01
    glass_transmit_prob: 0.5
