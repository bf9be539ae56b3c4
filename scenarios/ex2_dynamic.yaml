# Mission 2 on the dynamic cell: the nominal carry of ex2, the TPIK's command tracked by the arms'
# joint controllers on a discrete plant with gravity and effort limits, the bar a 0.5 kg body held
# by two grips whose internal wrench is logged.
mission: bimanual
description: ex2 on the dynamic cell (SAP plant, inverse-dynamics joint control, the bar a body).
expect: {goal: reached}
dt_s: 0.005
duration_s: 40.0
cell:
  object_origin_m: [0.5, 0.0, 0.59]
  object_length_m: 0.10
  grasp_tilt_deg: 30.0
  object_goal_m: [0.65, -0.35, 0.28]
  plant:
    mode: dynamic
    time_step_s: 0.0025
