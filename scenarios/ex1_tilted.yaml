# Mission 1's navigation from a tilted start: the vehicle starts rolled 0.3 rad and pitched -0.1 rad,
# beyond the horizontal attitude's 0.2 rad threshold, so that task activates and brings the tilt back.
mission: uvms
description: "Safe navigation from a start tilted 0.32 rad: the horizontal attitude acts."
expect: {goal: reached}
duration_s: 30.0
uvms:
  plan: navigation
  eta0: [8.5, 38.5, -36.0, 0.3, -0.1, 0.5]
  navigation_goal: [10.5, 37.5, -38.0, 0.0, -0.06, 0.5]
  current_m_s: [0.0, 0.1, 0.0]
