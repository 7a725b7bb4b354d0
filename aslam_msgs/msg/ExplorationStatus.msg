# State of the exploration loop, published by the explorer on /exploration/status.

uint8 IDLE=0
uint8 SELECTING=1                 # choosing the next goal
uint8 PLANNING=2                  # planning the A* path
uint8 MOVING=3                    # base is following the path, scans integrated every 0.5 m
uint8 PAUSED=4                    # waiting for LiDAR / odometry / map to come back
uint8 RETURNING_HOME=5
uint8 DONE=6                      # nothing left to explore and back home
uint8 ABORTED=7                   # cancelled by the user
uint8 FAILED=8                    # gave up (sensor silence, home unreachable, ...)

std_msgs/Header header
uint8 state
string state_name
string message                    # human-readable reason for the current state
string strategy
uint32 iteration                  # goals dispatched so far
uint32 max_iterations
float32 coverage_pct              # known share of the area of interest [%]
uint32 aoi_cells                  # cells of the area of interest
uint32 unknown_cells              # of which still unknown
float64 distance_m                # distance travelled by the base (odometry) [m]
uint32 scans_integrated
geometry_msgs/Point goal          # current goal [m, map frame]
uint32 goals_blacklisted          # active blacklist entries
uint32 goals_failed               # goals abandoned so far
