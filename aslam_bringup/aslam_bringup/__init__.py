"""Launch files, parameter files, the demo runner and the Foxglove layout for aslam."""
