# Result of one goal selection: every cluster, and the goal chosen from them.

std_msgs/Header header
string strategy                   # paper | nearest | explore_lite | info_gain
uint32 candidate_cells            # cells passing Algorithm 1's candidate test
Frontier[] frontiers
int32 selected                    # index into frontiers, -1 when the goal is home
bool go_home                      # no positive weight left: the goal is the start pose
geometry_msgs/Point goal          # goal actually chosen (after reachability adjustment) [m]
float64 compute_time_s            # wall time spent selecting [s]
