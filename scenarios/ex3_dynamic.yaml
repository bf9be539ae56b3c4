# Mission 3 on the dynamic cell: the nominal run of ex3 (the broker's ideal link), each agent's command
# tracked by its arm's joint controller on a discrete plant with gravity and effort limits, the bar a
# 0.5 kg body held by two grips whose internal wrench is logged.
mission: cooperative
description: ex3 on the dynamic cell (SAP plant, inverse-dynamics joint control, the bar a body).
expect: {goal: reached}
dt_s: 0.005
duration_s: 40.0
cell:
  object_origin_m: [0.5, 0.0, 0.59]
  object_length_m: 0.06
  grasp_tilt_deg: 20.0
  object_goal_m: [0.60, 0.40, 0.48]
  plant:
    mode: dynamic
    time_step_s: 0.0025
