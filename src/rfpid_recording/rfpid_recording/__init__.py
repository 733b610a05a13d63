"""rfpid_recording: MCAP recording as rosbag2 writes it.

Core modules (no rclpy): message_definitions (ros2msg schemas), mcap_writer, mcap_recovery,
bag_reader. Nodes and tools on rclpy: recorder_node (``rfpid_recorder``), bag_replay.
"""
