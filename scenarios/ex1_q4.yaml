# Mission 1, Q4's base: the landing alone, from the lab's waypoint (the vehicle starts there, 33 deg
# off the nodule, the 0.1 m/s current on), ending at touchdown aligned or not (plan: landing).
# report/ex1_runs.py runs it for four landing variants x three alignment gains x three initial headings
# (uvms.alignment.gain_1_s, min_rate_rad_s, uvms.landing.gated, the yaw of eta0 and navigation_goal).
mission: uvms
description: "Q4 base: landing from the waypoint, 0.1 m/s current, ends at touchdown."
duration_s: 40.0
dt_s: 0.02  # 4x the lab's 5 ms so that the 36 runs fit nox -s ex1's time; the landing moves <= 6 mm a step
hold_s: 0.5
recording: {meshcat_recording: false}
uvms:
  plan: landing
  eta0: [10.5, 37.5, -38.0, 0.0, -0.06, 0.5]
  navigation_goal: [10.5, 37.5, -38.0, 0.0, -0.06, 0.5]
  navigation_tolerance: {position_m: 0.05, orientation_rad: 0.02}
  current_m_s: [0.0, 0.1, 0.0]
  alignment: {gain_1_s: 0.1, min_rate_rad_s: 0.05}
  landing: {gated: true}
  workspace: {enabled: false}  # Q4 is about the alignment alone (the workspace task also turns the base)
