"""Obstacle files for refusal tests (rfpid_trajectory.obstacles format)."""

#: An urban map whose goal sits inside a closed shell: no planner can reach it.
WALLED_IN_GOAL = """\
space: {min: [0.0, 0.0, 0.0], max: [30.0, 30.0, 25.0]}
start: [4.0, 4.0, 2.0]
goal: [20.0, 20.0, 10.0]
obstacles:   # a closed shell around the goal, 4 m from it: nothing reaches it
  - {name: floor, min: [15.0, 15.0, 5.0], max: [25.0, 25.0, 6.0]}
  - {name: roof, min: [15.0, 15.0, 14.0], max: [25.0, 25.0, 15.0]}
  - {name: west, min: [15.0, 15.0, 5.0], max: [16.0, 25.0, 15.0]}
  - {name: east, min: [24.0, 15.0, 5.0], max: [25.0, 25.0, 15.0]}
  - {name: south, min: [15.0, 15.0, 5.0], max: [25.0, 16.0, 15.0]}
  - {name: north, min: [15.0, 24.0, 5.0], max: [25.0, 25.0, 15.0]}
"""
