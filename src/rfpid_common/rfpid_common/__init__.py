"""rfpid_common: what every RFPID package shares (the bottom of the package graph).

Core modules (no rclpy): parameter_spec (ParamSpec tables, validation), config_files
(ROS 2 parameter files, the installed config found through the ament index),
state_estimate (StateEstimate, quaternion helpers), ros_interface (the topic contract,
message <-> array conversions, CDR stamp reading; imports message types only).
rclpy support for the nodes: ros_node_support (parameters from specs, lockstep inboxes,
QoS, spinning and clean shutdown).
"""
