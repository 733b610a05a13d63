# Quadrotor parameters (paper Table 2). The `/**` section is read by every node: the plant
# simulates this airframe and the controllers use it as their model (mass in eq. 14, inertia
# in eq. 16, the mixing of eq. 3), as the paper does. SI units; every double is written with a
# decimal point (ROS 2 refuses an integer for a double).
/**:
  ros__parameters:
    # Table 2 says 15 kg, but at 15 kg the four rotors (about 11.2 N each at 1006.6 rad/s)
    # cannot hover. Every other value is the RflySim F450 model, whose mass is 1.4 kg.
    mass_kg: 1.4
    arm_length_m: 0.225                 # fuselage radius r
    thrust_coefficient: 1.105e-5        # c_T [N/(rad/s)^2]
    torque_coefficient: 1.779e-7        # c_M [N m/(rad/s)^2]
    inertia_kgm2: [2.11e-2, 2.19e-2, 3.66e-2]
    motor_time_constant_s: 0.02
    rotor_inertia_kgm2: 1.287e-4
    rotor_speed_max_radps: 1006.6       # C_R * 1 + w_b = 1148 - 141.4
    # "Air resistance coefficient 7e-2 ~ 7.5e-2 N/(m/s)^2", drawn from the run's seed and
    # redrawn during the flight: the paper's "unstable air resistance".
    drag_coefficient_range: [0.07, 0.075]
    drag_redraw_interval_s: 1.0
    damping_torque_coefficients: [3.5e-3, 3.9e-3, 3.4e-3]
    gravity_mps2: 9.81

plant:
  ros__parameters:
    # When a flight has failed (the run stops and reports why).
    envelope:
      volume_min_m: [-20.0, -20.0, 0.0]
      volume_max_m: [100.0, 100.0, 40.0]
      max_tilt_rad: 1.5707963267948966  # 90 degrees
      hard_landing_speed_mps: 2.0
      # Lost track: the 3-D tracking error |p - p_ref| stays above max_tracking_error_m for
      # lost_track_after_s; the flight fails with "lost track: ...". The plant never sees the
      # reference: this is checked on the flight's samples after it (headless, the launcher,
      # rfpid analyze; rfpid_sim.tracking_envelope); the plant only declares it. 10 m: twice the
      # largest error of any shipped flight (4.78 m: PID on the urban climb with the heavy
      # payload; every variant x test route x scenario x 3 seeds, and the training routes), far
      # below a flight that has left its route (tens of metres). 1 s: fifty position-loop periods.
      # 0.0 m turns the check off; 0.0 s fails at the first sample above the bound.
      max_tracking_error_m: 10.0
      lost_track_after_s: 1.0
