# Mission 2 (lab exercise 2): bimanual grasp of a 0.10 m bar, carried to its goal.
mission: bimanual
description: Two Pandas as one 14-DOF robot carry the bar from [0.5, 0, 0.59] to [0.65, -0.35, 0.28].
expect: {goal: reached}
dt_s: 0.005
duration_s: 40.0
cell:
  grasp_tolerance:
    position_m: 0.00025  # the tools hold the bar within 0.5 mm of its length
  object_origin_m: [0.5, 0.0, 0.59]
  object_length_m: 0.10
  grasp_tilt_deg: 30.0
  object_goal_m: [0.65, -0.35, 0.28]
  compare_lab_variant: true  # the summary (and the report) compare with the lab's zero reference
