"""rfpid_control: the paper's controllers (§II-IV) and their ROS 2 nodes.

Core modules (no rclpy): pid_axis, position_loop (eq. 10-14), attitude_loop (eq. 15-16),
membership, fuzzy_scheduler (§III, eq. 17-18), rbf_compensator (§IV, eq. 19-27),
gain_schedule (PID / FPID / RFPID behind one callable).
Nodes: position_loop_node (``rfpid_position_loop``), attitude_loop_node (``rfpid_attitude_loop``).
"""
