"""rfpid_trajectory: the paper's three reference routes (§V), the urban planner and the training routes.

Core modules (no rclpy): reference (ReferenceSample, Route), takeoff (the climb that starts every
route), stop (the smooth stop that ends a moving one), figure8 (eq. 28), saddle (eq. 29),
obstacles, planner, time_parameterisation, urban (case 3), training (the routes `rfpid tune`
tunes on, never a test route), routes (``make_route``, ``TEST_CASES``, ``TRAINING_CASES``).
Node: trajectory_node (``rfpid_trajectory``).
"""
