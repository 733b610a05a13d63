# Case 3 (paper §V, after its reference [32]): the urban flight space. The paper gives the
# space (80 x 80 x 25 m), the number of obstacles (12), the start [4, 4, 2] and the goal
# [60, 70, 15], but not the obstacles: these 12 city blocks and towers are ours.
# Plain YAML (not ros__parameters), metres, ENU map frame (z up, ground at z = 0); every box
# is axis-aligned, [min, max], and must lie inside the space. Read by
# rfpid_trajectory.obstacles.load_obstacle_map (each key is checked).
#
# Design: three obstacles sit on the straight line start -> goal (87.5 m), so the planner has
# to climb over a low block near the start and go round two towers; the other nine fill the
# city around the corridor without touching it.
space:
  min: [0.0, 0.0, 0.0]
  max: [80.0, 80.0, 25.0]
start: [4.0, 4.0, 2.0]
goal: [60.0, 70.0, 15.0]
obstacles:
  # On the straight line:
  - {name: mall, min: [12.0, 13.0, 0.0], max: [22.0, 24.0, 8.0]}         # low and wide: climb over
  - {name: central_tower, min: [27.0, 31.0, 0.0], max: [37.0, 43.0, 25.0]}  # full height: go round
  - {name: office_tower, min: [44.0, 50.0, 0.0], max: [52.0, 58.0, 20.0]}   # above the goal: go round
  # Around the corridor:
  - {name: depot, min: [4.0, 20.0, 0.0], max: [10.0, 28.0, 6.0]}
  - {name: hotel, min: [8.0, 40.0, 0.0], max: [18.0, 52.0, 22.0]}
  - {name: school, min: [18.0, 62.0, 0.0], max: [26.0, 74.0, 10.0]}
  - {name: museum, min: [30.0, 60.0, 0.0], max: [40.0, 72.0, 14.0]}
  - {name: warehouse, min: [40.0, 18.0, 0.0], max: [48.0, 26.0, 12.0]}
  - {name: bank, min: [50.0, 6.0, 0.0], max: [62.0, 18.0, 18.0]}
  - {name: garage, min: [56.0, 28.0, 0.0], max: [66.0, 36.0, 9.0]}
  - {name: radio_mast, min: [62.0, 40.0, 0.0], max: [74.0, 50.0, 25.0]}
  - {name: apartments, min: [66.0, 62.0, 0.0], max: [76.0, 76.0, 16.0]}
