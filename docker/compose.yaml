# Robot and off-board computer on one DDS domain (host networking, as DDS discovery needs).
#   docker compose -f docker/compose.yaml up --build
# On two machines: run `robot` on the robot and `offboard` + `foxglove_bridge` on the laptop,
# each with the same ROS_DOMAIN_ID. Foxglove: open ws://127.0.0.1:8765 on the laptop.
# Host networking (DDS discovery needs it) publishes no ports: the bridge binds 127.0.0.1
# itself. To serve viewers on other machines, put a token in /etc/aslam/viewer.token (mode
# 0600), mount /etc/aslam read-only as `robot` does, and add to the bridge command
#   -p address:=0.0.0.0 -p token_file:=/etc/aslam/viewer.token
# then open ws://<laptop>:8765/?token=<the token> (the Foxglove web app also needs
#   -p allowed_origins:="['https://app.foxglove.dev']").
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
      ros2 run aslam_tools foxglove_bridge --ros-args -p address:=127.0.0.1 -p port:=8765
