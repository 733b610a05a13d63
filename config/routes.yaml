# Reference routes of the paper's §V, read by the trajectory node and by `rfpid run`
# (rfpid_trajectory.routes.make_route; every key is checked against routes.SPECS, a typo is
# refused). ENU map frame (z up), SI units; every double is written with a decimal point.
trajectory:
  ros__parameters:
    # The vehicle starts at rest on the ground at the origin (paper §V). A quintic climb of
    # takeoff_s joins that rest state to the route's first point and initial velocity, so the
    # reference has no step; 0.0 gives the paper's literal step. 2 s: the paper's attitude
    # errors settle by t = 2 s (Figs. 10, 13) and its first saddle y sign change is at t = 2 s.
    # The urban climb (6 m in 2 s) peaks at 5.6 m/s and 8.7 m/s^2, above the urban limits
    # below, which bind the planned part only: lengthen takeoff_s for a gentler start.
    takeoff_s: 2.0
    figure8:                    # case 1, eq. (28)
      # Eq. (28) taken literally (t in s) has a 0.7 s period. A least-squares fit of the y sign
      # changes the paper reports (t = 2.5, 7, 12, 15.5 s, Fig. 9(b)) gives 6.29 s: 2*pi.
      time_scale_s: 6.283185307179586
      amplitude_m: 1.0          # the "1 *" of eq. (28)
      # The paper does not give the height. 1 m: four rotor diameters above the ground (out of
      # ground effect for the F450's 10-inch props) and a gentle 1 m climb.
      altitude_m: 1.0
      duration_s: 20.0          # the paper's flights last 20 s (Figs. 9, 10)
    saddle:                     # case 2, eq. (29)
      # Same fit as figure8 on the y sign changes of Fig. 12(b) (t = 2, 6.8, 11.5, 15.8 s,
      # spacing 4.61 s = 0.8 * T).
      time_scale_s: 5.76
      amplitude_m: 1.0          # the "1 *" of x and y in eq. (29)
      z_amplitude_m: 0.72       # eq. (29)
      # Eq. (29)'s z is read as height above altitude_m. 1.5 m keeps the lowest point at
      # 0.78 m, still out of ground effect.
      altitude_m: 1.5
      duration_s: 20.0          # the paper's flights last 20 s (Figs. 12, 13)
    urban:                      # case 3: planned route from [4, 4, 2] to [60, 70, 15]
      obstacles_file: urban_obstacles.yaml   # relative to this file's folder
      # 1 m from every wall: more than the F450's whole span (0.45 m motor to motor, about
      # 0.7 m prop tip to prop tip), room for tracking errors of a few decimetres.
      clearance_m: 1.0
      # The planner grows the boxes by a further 0.5 m so that the rounded corners of the
      # smoothed route can cut inside the planned polyline and still keep clearance_m.
      corner_margin_m: 0.5
      # 5 m/s and 2.5 m/s^2 (about 14 degrees of tilt): the ~92 m route takes ~22 s, close to
      # the paper's 20 s flights, well inside the F450's thrust (thrust-to-weight ~3.3).
      max_speed_mps: 5.0
      max_accel_mps2: 2.5
      # 5 m/s^3 (a tilt rate of about 30 deg/s): no velocity change, however small, becomes an
      # acceleration spike shorter than a few position-loop periods (50 Hz).
      max_jerk_mps3: 5.0
      # 1 m cells: A* over 80 x 80 x 25 cells plans in well under a second; the route is then
      # shortened off the grid, so a finer grid changes its length by < 0.1 m (0.5 m cells
      # take several seconds). A gap narrower than 2 * (clearance_m + corner_margin_m) plus
      # one cell is closed to the planner.
      grid_resolution_m: 1.0
