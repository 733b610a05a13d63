"""rfpid_sim: the quadrotor plant of the paper (eq. 1-5) and its ROS 2 node.

Core modules (no rclpy): parameter_spec, quadrotor_params, rotor_mixing,
air_drag, quadrotor_plant, flight_envelope.
"""
