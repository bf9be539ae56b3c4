# Mission 3 under stress: a goal below the table's safe height (z = 0.02 m, the tools' minimum
# altitude is 0.15 m) in front of the right base, with the tools tilted 70 deg about their y axes
# (the wrists' q6 flexed toward their upper limit, 3.75 rad). On the way down the left wrist (q6)
# and the right elbow (q4, folding toward -3.07 rad) enter their joint-limit buffers; near the
# table both tools enter their minimum-altitude buffers. Each arm then has two safety rows above
# activation 0.5 during cooperate (right: q4 and minimum altitude; left: q6 and minimum altitude;
# expect.safety_active: a run where one stays below exits 1). The agents' non-cooperative twists
# depart from the desired one, the broker weighs the more constrained agent more, and the pair's
# cooperative twist departs from the desired one until the bar creeps to a stop short of the goal;
# the stall detector ends the cooperation near 40 s (reported "goal not reached: stalled").
# The bar comes down at 0.19 m/s into the tools' minimum-altitude buffers: the largest change of
# the command between two steps is 0.115 rad/s there (right q3, 14.46 s; 0.054 rad/s with the
# previous goal [0.82, 0.15, 0.08] and 20 deg).
# With a 20 deg tilt, goals of this kind ([0.82, 0.15, 0.08], [0.72, -0.01, 0.01]) stall the pair
# with the right elbow at 0.45-0.55 and the minimum altitude at 0.35-0.43: the bar stops before
# both rows of one arm are half into their buffers.
mission: cooperative
description: Carry toward [0.86, 0.21, 0.02] with the tools tilted 70 deg; the right elbow, the left wrist and both tools' minimum altitude hold the pair back.
expect: {goal: not_reached, because: "the right elbow, the left wrist and both tools' minimum altitude hold the bar back", safety_active: [right_q4, right_min_altitude, left_q6, left_min_altitude]}
dt_s: 0.005
duration_s: 50.0
cell:
  grasp_tolerance:
    position_m: 0.00025  # the tools hold the bar within 0.5 mm of its length
  object_origin_m: [0.5, 0.0, 0.59]
  object_length_m: 0.06
  grasp_tilt_deg: 70.0
  object_goal_m: [0.86, 0.21, 0.02]
  joint_limits:
    gain_1_s: 0.25
  min_altitude:
    gain_1_s: 0.25
  object_pose:
    gain_1_s: 4.0
