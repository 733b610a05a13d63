"""rfpid_bringup: the ``rfpid`` command and the node graph's bring-up (the top of the package graph).

cli (``rfpid``), cli_support, cli_analyze, cli_bags, graph_description (the nodes of a launched
graph, shared by the launcher and launch/rfpid.launch.py), launcher, process_supervisor,
ros_environment, flight_monitor.
"""
