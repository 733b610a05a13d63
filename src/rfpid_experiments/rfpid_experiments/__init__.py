"""rfpid_experiments: experiments on the controllers, without DDS.

headless_run (the closed loop of plant, cascade and route in one process), flight_metrics
(Table 3 and the metrics beside it), comparison (controllers x routes x seeds),
run_analysis (flights read back from MCAP recordings), analysis_report and flight_plots
(the paper's tables and Figs. 8-13 for our flights). No module imports rclpy.
"""
