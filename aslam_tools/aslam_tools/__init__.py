"""MCAP bag record/play, Foxglove bridge, map saver and run reports for aslam."""
