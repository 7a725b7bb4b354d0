# aslam on a full ROS 2 Jazzy install: the robot and off-board images are this one image.
#   docker build -f docker/Dockerfile -t aslam:jazzy .
FROM ros:jazzy-ros-base

SHELL ["/bin/bash", "-c"]
ENV DEBIAN_FRONTEND=noninteractive PIP_BREAK_SYSTEM_PACKAGES=1

# Debian/ROS packages for everything that has one.
RUN apt-get update && apt-get install -y --no-install-recommends \
        python3-pip python3-colcon-common-extensions \
        python3-numpy python3-scipy python3-sklearn python3-skimage python3-serial \
        python3-yaml python3-pil python3-matplotlib python3-websockets python3-pytest \
        ros-jazzy-tf2-msgs ros-jazzy-nav-msgs ros-jazzy-sensor-msgs \
        ros-jazzy-geometry-msgs ros-jazzy-visualization-msgs ros-jazzy-diagnostic-msgs \
        ros-jazzy-rosbag2-storage-mcap ros-jazzy-foxglove-bridge \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /aslam
COPY requirements.txt /aslam/requirements.txt
# PyPI only where no apt package exists, pinned as in requirements.txt.
RUN grep -E '^(kiss-icp|tcod|pyastar2d|mcap|mcap-ros2-support|rosbags|foxglove-sdk)==' \
        requirements.txt > /tmp/pip-only.txt \
    && pip3 install --no-cache-dir -r /tmp/pip-only.txt

COPY aslam_msgs /aslam/src/aslam_msgs
COPY aslam_common /aslam/src/aslam_common
COPY aslam_testing /aslam/src/aslam_testing
COPY aslam_usp /aslam/src/aslam_usp
COPY aslam_lora_protocol /aslam/src/aslam_lora_protocol
COPY aslam_lidar_driver /aslam/src/aslam_lidar_driver
COPY aslam_base_lora /aslam/src/aslam_base_lora
COPY aslam_slam /aslam/src/aslam_slam
COPY aslam_frontier /aslam/src/aslam_frontier
COPY aslam_planner /aslam/src/aslam_planner
COPY aslam_explorer /aslam/src/aslam_explorer
COPY aslam_sim /aslam/src/aslam_sim
COPY aslam_bringup /aslam/src/aslam_bringup
COPY aslam_tools /aslam/src/aslam_tools
COPY aslam_eval /aslam/src/aslam_eval
RUN source /opt/ros/jazzy/setup.bash && colcon build --base-paths src

COPY docker/entrypoint.sh /entrypoint.sh
ENTRYPOINT ["/entrypoint.sh"]
CMD ["ros2", "launch", "aslam_bringup", "offboard.launch.py"]
