# Mission 1 (exercise 1): safe navigation to the waypoint, landing aligned to the nodule (the
# descent gated by the misalignment and by the reach), fixed-base manipulation of the nodule.
# A 0.1 m/s sea current pushes the vehicle all the time; once landed, friction on the seabed holds it.
mission: uvms
description: Navigate, land aligned to the nodule with a 0.1 m/s current, reach the nodule with the tool.
duration_s: 120.0
uvms:
  eta0: [8.5, 38.5, -36.0, 0.0, -0.06, 0.5]
  navigation_goal: [10.5, 37.5, -38.0, 0.0, -0.06, 0.5]
  navigation_tolerance: {position_m: 0.05, orientation_rad: 0.02}
  current_m_s: [0.0, 0.1, 0.0]
  alignment: {gain_1_s: 0.1, min_rate_rad_s: 0.05}
  landing: {gated: true}
  workspace: {enabled: true}
