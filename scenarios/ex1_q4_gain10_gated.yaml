# Mission 1, Q4: alignment gain 1.0 with the project's landing (descent gated by the misalignment, alignment rate floor 0.05 rad/s).
mission: uvms
description: "Q4: alignment gain 1.0, landing gated: true."
expect: {goal: not_reached, because: "no workspace task: the nodule is out of reach (Q4, Q5)"}
duration_s: 45.0
uvms:
  eta0: [8.5, 38.5, -36.0, 0.0, -0.06, 0.5]
  navigation_goal: [10.5, 37.5, -38.0, 0.0, -0.06, 0.5]
  navigation_tolerance: {position_m: 0.05, orientation_rad: 0.02}
  current_m_s: [0.0, 0.1, 0.0]
  alignment: {gain_1_s: 1.0, min_rate_rad_s: 0.05}
  landing: {gated: true}
  workspace: {enabled: false}  # Q4 is about the alignment alone (the workspace task also turns the base)
