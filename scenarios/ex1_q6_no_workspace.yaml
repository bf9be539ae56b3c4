# Mission 1, Q6: the waypoint is 3 m (horizontally) from the nodule; workspace task enabled: false.
# Without it the vehicle lands where it was sent and the nodule is out of the arm's reach;
# with it the landing pulls the arm base to within reach (and the descent waits for it).
mission: uvms
description: "Q6: waypoint 3 m from the nodule, workspace task: false."
expect: {goal: not_reached, because: "the workspace task is off (Q6)"}
duration_s: 45.0
uvms:
  eta0: [8.5, 38.5, -36.0, 0.0, -0.06, 0.5]
  navigation_goal: [9.3321, 38.2471, -38.0, 0.0, -0.06, 0.5]
  navigation_tolerance: {position_m: 0.05, orientation_rad: 0.02}
  current_m_s: [0.0, 0.1, 0.0]
  alignment: {gain_1_s: 0.1, min_rate_rad_s: 0.05}
  landing: {gated: true}
  workspace: {enabled: false}
