# Mission 1 with altimeter outages (none: no reading, the last value held): 2 s during the
# navigation and 2 s during the landing's descent. The vehicle holds its depth while the reading is stale.
mission: uvms
description: "Mission 1, altimeter outages 4-6 s (navigation) and 25-27 s (landing), outage_mode: none."
expect: {goal: reached}
duration_s: 60.0
uvms:
  eta0: [8.5, 38.5, -36.0, 0.0, -0.06, 0.5]
  navigation_goal: [10.5, 37.5, -38.0, 0.0, -0.06, 0.5]
  navigation_tolerance: {position_m: 0.05, orientation_rad: 0.02}
  current_m_s: [0.0, 0.1, 0.0]
  alignment: {gain_1_s: 0.1, min_rate_rad_s: 0.05}
  landing: {gated: true}
  workspace: {enabled: true}
  altimeter:
    outages_s: [[4.0, 6.0], [25.0, 27.0]]
    outage_mode: none
    max_age_s: 0.3
