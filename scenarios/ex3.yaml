# Mission 3 (lab exercise 3): two Pandas, each with its own TPIK, carry a 0.06 m bar together,
# joined only by the cooperation broker (an ideal link here).
mission: cooperative
description: Two agents carry the bar from [0.5, 0, 0.59] to [0.60, 0.40, 0.48]; ideal communication.
expect: {goal: reached}
dt_s: 0.005
duration_s: 40.0
cell:
  grasp_tolerance:
    position_m: 0.00025  # the tools hold the bar within 0.5 mm of its length
  object_origin_m: [0.5, 0.0, 0.59]
  object_length_m: 0.06
  grasp_tilt_deg: 20.0
  object_goal_m: [0.60, 0.40, 0.48]
