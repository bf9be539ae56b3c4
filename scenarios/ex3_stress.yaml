# Mission 3 under stress: a low goal near the left base. The left arm's elbow (q4) folds into
# its joint-limit buffer and both tools enter their minimum-altitude buffers; the left agent
# cannot move the bar further toward its base, the broker weighs it more, and the pair's
# cooperative twist departs from the desired one (the bar stops short of the goal).
mission: cooperative
description: Carry toward [0.30, 0.10, 0.17]; the left elbow limit and minimum altitude hold the pair back.
expect: {goal: not_reached, because: "a joint limit and minimum altitude hold the bar back"}
dt_s: 0.005
duration_s: 14.0
cell:
  object_origin_m: [0.5, 0.0, 0.59]
  object_length_m: 0.06
  grasp_tilt_deg: 20.0
  object_goal_m: [0.30, 0.10, 0.17]
