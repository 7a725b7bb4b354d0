#!/usr/bin/env bash
# Source ROS 2 Jazzy and the aslam workspace, then run the command (a ros2 launch/run line).
set -e
source /opt/ros/jazzy/setup.bash
source /aslam/install/setup.bash
exec "$@"
