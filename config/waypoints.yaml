# The waypoints case (`rfpid run --case waypoints`, `rfpid launch --case waypoints`, trajectory
# node `case: waypoints`): a route of your own without code. Named by the trajectory parameter
# waypoints.file (config/routes.yaml); `rfpid run --case waypoints --waypoints FILE` flies another
# file. Plain YAML (not ros__parameters), metres, ENU map frame (x east, y north, z up, ground at
# z = 0); read by rfpid_trajectory.waypoints (every key is checked, an unknown key is refused).
#
# The vehicle climbs from rest at the origin to the first point (in takeoff_s of routes.yaml, or
# longer if the limits below need it: here 2.88 s, the jerk limit's (60 * 2 m / 5)^(1/3)), flies
# the polyline smoothed and timed like the urban route (straight segments, rounded corners, rest
# to rest within the limits below), and hovers at the last point. Before anything flies, the
# whole route is checked (rfpid_trajectory.route_validation): inside the flight volume, within
# the position loop's speed, acceleration, tilt and thrust limits, and clear of the obstacles of
# waypoints.obstacles_file when one is named. Integers are fine here (this is not a ROS file).

# At least 2 points [x, y, z]; consecutive points at least 1 mm apart. This example: a 6 m x 6 m
# loop at 2 to 3 m height, climbing 1 m on the second leg, back to its start (24.2 m).
waypoints:
  - [0.0, 0.0, 2.0]     # straight above the origin: the climb is vertical, rest to rest
  - [6.0, 0.0, 2.0]
  - [6.0, 6.0, 3.0]
  - [0.0, 6.0, 3.0]
  - [0.0, 0.0, 2.0]

# Limits of the timed route. 1.5 m/s and 2 m/s^2 (about 12 degrees of tilt): about the figure-8's
# pace, so each 90-degree corner, rounded at up to 1.5 m/s, passes within 0.29 v^2 / a = 0.33 m
# of its waypoint. The position loop allows up to 5 m/s (3 m/s in z) and 8 m/s^2.
max_speed_mps: 1.5
max_accel_mps2: 2.0
# Optional (default 5.0, the urban route's): no velocity change, however small, becomes an
# acceleration spike shorter than a few position-loop periods.
max_jerk_mps3: 5.0
