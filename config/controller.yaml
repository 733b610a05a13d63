# Cascade PID gains (paper eq. 10-16), read by the position-loop and attitude-loop nodes and by
# `rfpid run`. Errors are desired - actual, so every gain is non-negative. World ENU, body FLU.
# The gains were tuned by hand on the figure-8 (the paper: "selected as the optimal control
# coefficient after multiple attempts"); the inner loops are about 3x faster than the outer ones.
position_loop:
  ros__parameters:
    # Position PID (eq. 10, 13 are P only; I and D exist so FPID/RFPID can schedule them).
    position_kp: [3.0, 3.0, 3.0]        # [1/s]
    position_ki: [0.0, 0.0, 0.0]        # [1/s^2]
    position_kd: [0.0, 0.0, 0.0]        # [-]
    position_integral_limit_mps: 1.0
    max_speed_xy_mps: 5.0
    max_speed_z_mps: 3.0
    # Velocity PID (eq. 12 horizontal, eq. 14 vertical).
    velocity_kp: [8.0, 8.0, 8.0]        # [1/s]
    velocity_ki: [1.0, 1.0, 2.0]        # [1/s^2]
    velocity_kd: [0.05, 0.05, 0.05]     # [-]
    velocity_integral_limit_mps2: 3.0
    max_accel_xy_mps2: 8.0
    max_accel_z_mps2: 8.0
    max_tilt_rad: 0.6
    thrust_min_fraction: 0.05
    thrust_max_fraction: 0.9
    # Not in the paper: feed the reference's velocity / acceleration forward. Off, as in the paper.
    velocity_feedforward: false
    acceleration_feedforward: false
    yaw_mode: hold                      # hold | track

attitude_loop:
  ros__parameters:
    angle_kp: [10.0, 10.0, 3.0]         # eq. (15) K_Theta, roll/pitch/yaw [1/s]
    max_rate_radps: [3.5, 3.5, 2.0]
    rate_kp: [30.0, 30.0, 8.0]          # eq. (16) body-rate PID [1/s]
    rate_ki: [5.0, 5.0, 2.0]
    rate_kd: [0.3, 0.3, 0.0]
    rate_integral_limit_radps2: 20.0
    max_angular_accel_radps2: 200.0
