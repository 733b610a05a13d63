"""rfpid_sim: the quadrotor plant of the paper (eq. 1-5) and its ROS 2 node.

Core modules (no rclpy): quadrotor_params, rotor_mixing (eq. 3), air_drag,
quadrotor_plant (eq. 1-2, with the gyroscopic and damping terms of eq. 5), flight_envelope, sim_timing.
Node: plant_node (``rfpid_plant``).
"""
