# Mission 1, Q4: alignment gain 0.1 with the lab's landing (descent independent of the alignment, plain proportional alignment).
mission: uvms
description: "Q4: alignment gain 0.1, landing gated: false."
expect: {goal: not_reached, because: "the lab's landing at gain 0.1 lands misaligned (Q4)"}
duration_s: 45.0
uvms:
  eta0: [8.5, 38.5, -36.0, 0.0, -0.06, 0.5]
  navigation_goal: [10.5, 37.5, -38.0, 0.0, -0.06, 0.5]
  navigation_tolerance: {position_m: 0.05, orientation_rad: 0.02}
  current_m_s: [0.0, 0.1, 0.0]
  alignment: {gain_1_s: 0.1, min_rate_rad_s: 0.0}
  landing: {gated: false}
  workspace: {enabled: false}  # Q4 is about the alignment alone (the workspace task also turns the base)
