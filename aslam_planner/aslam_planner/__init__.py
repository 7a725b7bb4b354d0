"""A* path planning on the inflated occupancy grid.

Public API for other packages: ``core.path_planner`` (PathPlanner, PlannerConfig, PlanResult),
``core.costmap`` (CostmapConfig, build_costmap, UNKNOWN_POLICIES), ``core.inflate``
(clearance_m, inflate) and ``core.astar`` (GridAStar, CARDINAL, DIAGONAL). The other modules
are implementation details.
"""
