# Mission 3 over a poor link: every message is lost with probability 0.3 and the replies
# arrive 3 control periods late (seeded: the run is a pure function of this file).
mission: cooperative
description: The nominal carry with 30 % message loss and a 3-period delay between agents and broker.
expect: {goal: reached}
dt_s: 0.005
duration_s: 40.0
seed: 3
cell:
  grasp_tolerance:
    position_m: 0.00025  # the tools hold the bar within 0.5 mm of its length
  object_origin_m: [0.5, 0.0, 0.59]
  object_length_m: 0.06
  grasp_tilt_deg: 20.0
  object_goal_m: [0.60, 0.40, 0.48]
cooperative:
  broker:
    delay_periods: 3
    loss_probability: 0.3
    timeout_s: 0.1
