# Mission 3 under stress: a low goal in front of the right base. The right elbow (q4) enters its
# joint-limit buffer and both tools their minimum-altitude buffers (safety gains lowered, a firm
# object task): the right agent cannot bring the bar lower, the broker weighs it more, and the
# pair's cooperative twist departs from the desired one. The bar stops short of the goal; the
# stall detector ends the cooperation (reported "goal not reached: stalled").
mission: cooperative
description: Carry toward [0.82, 0.15, 0.08]; the right elbow limit and both tools' minimum altitude hold the pair back.
expect: {goal: not_reached, because: "a joint limit and both tools' minimum altitude hold the bar back"}
dt_s: 0.005
duration_s: 24.0
cell:
  grasp_tolerance:
    position_m: 0.00025  # the tools hold the bar within 0.5 mm of its length
  object_origin_m: [0.5, 0.0, 0.59]
  object_length_m: 0.06
  grasp_tilt_deg: 20.0
  object_goal_m: [0.82, 0.15, 0.08]
  joint_limits:
    gain_1_s: 0.25
  min_altitude:
    gain_1_s: 0.25
  object_pose:
    gain_1_s: 4.0
