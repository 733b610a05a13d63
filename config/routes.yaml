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
    # A route still moving at its end (figure-8, saddle, Lissajous) comes to rest with a quintic of
    # stop_s from its end state, instead of a velocity step that spikes the attitude setpoint (and
    # the reported attitude error range) in the last samples. 0.0 gives the paper's step.
    stop_s: 2.0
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
    # Training routes (rfpid_trajectory.training): the controllers are tuned on these, never on
    # the three test routes above. Together they span the test routes' range after the climb
    # (figure8 1.6 m/s peak, 2.1 m/s^2; saddle 1.55 m/s, 1.9 m/s^2; urban 5 m/s, 2.5 m/s^2,
    # 5 m/s^3, climbs at 2.3 m/s) with other shapes: no 2:1 figure-8, no saddle, no obstacles.
    train_steps:                # rest-to-rest moves between hover points, a hold after each
      # x, y, z of each hover point [m]. (0, 0, 2): the climb ends straight above the origin at
      # the urban start's height. Then +8 m in x (the longest move: 3.3 m/s under the limits
      # below), +5 m in y, +6 m in z (a climb at 2.8 m/s, above the urban climb's 2.3 m/s), a
      # 5.8 m diagonal descent in x, y and z, and a small 2 m step in x (1.5 m/s): large and
      # small steps on every axis, 24.8 s in all with the holds.
      hover_points_m: [0.0, 0.0, 2.0, 8.0, 0.0, 2.0, 8.0, 5.0, 2.0, 8.0, 5.0, 8.0, 4.0, 2.0, 5.0, 2.0, 2.0, 5.0]
      # 1 s of hover after each move: the step response's settling is flown and scored, and
      # the five moves still fit in 25 s.
      hold_s: 1.0
      # The urban route's limits (see urban above), so that the moves accelerate, brake and
      # jerk exactly as hard as the planned urban route does; 8 m is too short to reach 5 m/s.
      max_speed_mps: 5.0
      max_accel_mps2: 2.5
      max_jerk_mps3: 5.0
    train_circle:               # horizontal circle, counter-clockwise, from above the origin
      # 10 m at 5 m/s: the urban route's top speed with a centripetal 5^2/10 = 2.5 m/s^2, its
      # acceleration limit, held for 12 s instead of a few seconds per corner. The circle
      # spans x in [-10, 10], y in [0, 20]: 10 m inside the flight volume.
      radius_m: 10.0
      speed_mps: 5.0
      # The urban start's height; the climb to it is vertical and rest to rest.
      altitude_m: 2.0
      # 4 s ramps from and back to rest: the tangential peak (1.875 * 5 / 4 = 2.3 m/s^2, at half
      # speed) plus the growing centripetal part never exceeds the cruise's 2.5 m/s^2, and the
      # ramps' jerk (3.2 m/s^3) stays under the urban limit of 5 m/s^3; 3 s would not.
      ramp_s: 4.0
      # 4 s up, 12 s at 5 m/s, 4 s down: 80 m, 1.3 laps.
      duration_s: 20.0
    train_lissajous:            # 3-D Lissajous curve, x:y:z = 3:2:1 cycles per period
      # 16 s per period with 1.5 m amplitudes: peak 2.2 m/s (RMS 1.5) and 2.2 m/s^2 (RMS 1.6),
      # just above the figure-8's 1.6 m/s and 2.1 m/s^2, so the slow periodic regime is
      # covered, with a curvature that changes along the curve.
      period_s: 16.0
      # 3:2 in x:y: not eq. (28)'s 2:1 (refused), a different crossing pattern (three lobes
      # along y, two along x); one slow z cycle per period.
      x_cycles: 3
      y_cycles: 2
      z_cycles: 1
      x_amplitude_m: 1.5
      y_amplitude_m: 1.5
      # +-1 m of height at 0.4 m/s peak (the saddle's z moves at 0.3 m/s).
      z_amplitude_m: 1.0
      # Centre at 2 m: the lowest point is 1 m, out of ground effect.
      altitude_m: 2.0
      # One whole period: every part of the curve is flown once, and it closes at its start.
      duration_s: 16.0
    train_corners:              # the urban regime without its map: climb into the limits, corners, a step
      # The take-off climbs 6 m in 2 s to the first point, as the urban route's climb does (5.6 m/s,
      # 8.7 m/s^2 at its peak: beyond the limits, which bind the planned part only). Then 135 m of
      # polyline with five corners, two climbs (+4 m, +6 m) and a descent (-8 m), flown like urban.
      waypoints_m: [4.0, 4.0, 2.0, 28.0, 4.0, 2.0, 28.0, 24.0, 6.0, 8.0, 24.0, 6.0, 8.0, 44.0, 12.0,
                    32.0, 44.0, 12.0, 32.0, 20.0, 4.0]
      max_speed_mps: 5.0        # the urban route's limits
      max_accel_mps2: 2.5
      max_jerk_mps3: 5.0
      hold_s: 1.0
      # A 4.5 m step at once: the velocity setpoint, the acceleration command and the tilt saturate.
      step_m: [4.0, 0.0, 2.0]
      step_hold_s: 4.0
    waypoints:                  # your own route: the points and limits of a file (rfpid_trajectory.waypoints)
      # waypoints: [[x, y, z], ...] plus max_speed_mps, max_accel_mps2 (and max_jerk_mps3) in a plain
      # YAML file, relative to this file's folder (`rfpid run --case waypoints --waypoints FILE`
      # flies another). Smoothed and timed like the urban route, after the take-off climb.
      file: waypoints.yaml
      # An obstacle file in the urban format (e.g. urban_obstacles.yaml) the route is checked
      # against before the flight, not planned around; empty: no obstacles.
      obstacles_file: ""
      clearance_m: 1.0          # as urban.clearance_m
    # Every flight's route is checked before anything flies (rfpid_trajectory.route_validation):
    # finite, inside the plant's flight volume, clear of the obstacles, and after the climb within
    # the position loop's speed, acceleration, tilt and thrust limits.
    validation:
      # Distance kept from the faces of the flight volume (plant envelope.volume_min_m /
      # volume_max_m), not from the floor where every flight starts: room for tracking errors.
      volume_margin_m: 1.0
