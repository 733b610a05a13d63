"""rfpid_trajectory: the paper's three reference routes (§V) and the urban planner.

Core modules (no rclpy): reference (ReferenceSample, Route), takeoff, figure8
(eq. 28), saddle (eq. 29), obstacles, planner, time_parameterisation, urban
(case 3), routes (``make_route``).
"""
