# Robot and off-board computer on one DDS domain (host networking, as DDS discovery needs).
#   docker compose -f docker/compose.yaml up --build
# On two machines: run `robot` on the robot and `offboard` + `foxglove_bridge` on the laptop,
# each with the same ROS_DOMAIN_ID. Foxglove: open ws://<offboard host>:8765.
x-aslam: &aslam
  image: aslam:jazzy
  build:
    context: ..
    dockerfile: docker/Dockerfile
  network_mode: host
  ipc: host
  restart: unless-stopped
  environment:
    ROS_DOMAIN_ID: "42"
    RMW_IMPLEMENTATION: rmw_fastrtps_cpp
    # 16 MB shared-memory segments: 1 MB maps no longer crowd out best-effort scans
    FASTRTPS_DEFAULT_PROFILES_FILE: /aslam/install/aslam_tools/share/aslam_tools/config/fastdds_large_messages.xml

services:
  robot:
    <<: *aslam
    devices:
      - /dev/ttyUSB0:/dev/ttyUSB0
    volumes:
      - /etc/aslam:/etc/aslam:ro
    command: >-
      ros2 launch aslam_bringup robot.launch.py
      lidar_host:=192.168.1.10 base_port:=/dev/ttyUSB0 key_file:=/etc/aslam/lora.key

  offboard:
    <<: *aslam
    command: >-
      ros2 launch aslam_bringup offboard.launch.py foxglove:=false

  foxglove_bridge:
    <<: *aslam
    command: >-
      ros2 run aslam_tools foxglove_bridge --ros-args -p host:=0.0.0.0 -p port:=8765
