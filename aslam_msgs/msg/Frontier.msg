# One frontier cluster found by goal selection (k-means++ over candidate cells).
# Positions are in header.frame_id of the enclosing FrontierArray (normally "map").

geometry_msgs/Point centroid      # mean position of the cluster's candidate cells [m]
geometry_msgs/Point best_cell     # the cluster's candidate with the largest weight [m]
uint32 size                       # C_k: number of candidate cells in the cluster
float64 distance_m                # Euclidean (or path) distance robot -> best_cell [m]
float64 weight                    # strategy score of best_cell (paper: C_k / sqrt(d)); 0 = excluded
bool in_aoi                       # best_cell lies inside the area of interest
bool blacklisted                  # best_cell is inside an active blacklist radius
