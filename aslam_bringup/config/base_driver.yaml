# aslam_base_lora `base_driver`: authenticated LoRa link to the mecanum base (follow_path).
# On the robot: port = the LoRa module's serial device; key_file shared with the base.
# The demo sets port (the emulator's pty) and key_file (~/.config/aslam/lora.key).
base_driver:
  ros__parameters:
    port: /dev/ttyUSB0
    baud: 9600
    sf: 7
    bw_khz: 125.0
    region: EU868
    sub_band: g3                  # 869.4-869.65 MHz, 10 % duty cycle
    max_packet: 58                # E32-class module
    key_file: ''
    wheel_radius: 0.05            # keep equal to the base (sim: wheel_radius_m)
    l: 0.2
    b: 0.2
    max_speed_mps: 0.3            # path following speed on the base
    telemetry_period: 1.0
    command_timeout: 1.0          # deadman on the base
    follow_plan_topic: false      # the explorer drives through the follow_path action
